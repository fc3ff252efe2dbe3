"""Golden cases and the cross-check kit for other implementations of PER + CLA + DDPG.

* ``format``: typed values, canonical JSON, the JSON Schema checker, the manifest.
* ``build`` and ``cases/``: the generators; ``generate``: ``refcla golden generate``.
* ``runner``: compare outputs with expectations, the per-unit report.
* ``adapter``: the adapter protocol (Python objects and ``--exec`` JSON lines).
* ``verify``: ``refcla golden verify`` and ``refcla golden check``.
* ``adapters/``: the reference adapter and a deliberately broken one.
* ``cli``: the argparse sub-commands.

The files live in ``data/`` (``MANIFEST.json`` lists them with their sha256) and the
schemas in ``schema/``; ``docs/golden-format.md`` and ``docs/cross-check.md`` explain.
Importing this package is cheap; the sub-modules load NumPy when used.
"""

__all__: list[str] = []
