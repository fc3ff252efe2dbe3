"""The case generators, one ``build_*`` function per unit (see ``refcla.golden.generate``)."""
