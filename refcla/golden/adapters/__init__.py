"""Example adapters: ``refcla_adapter.RefclaAdapter`` (passes everything) and
``broken.BrokenAdapter`` (two classic bugs, which the kit must flag)."""
