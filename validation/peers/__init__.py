"""Adapters for peer PER libraries and the generator of ``docs/peers.md``.

One module per peer (``cpprb_adapter``, ``tianshou_adapter``, ``torchrl_adapter``,
``flashbax_adapter``); each adapter only translates the peer's API into the kit's
protocol (``docs/cross-check.md``). ``python -m validation.peers.report`` runs the kit on
every installed peer, stores the raw results under ``validation/peers/results/`` and
rebuilds ``docs/peers.md`` (``--from-results`` rebuilds it without the peers).
"""
