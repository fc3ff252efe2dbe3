"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.

Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden
verify`` checks the shipped manifest against it, so that editing the case files
together with their manifest is caught (docs/decisions.md#GK4).
"""

SHIPPED_MANIFEST_SHA256 = "5bab2be3f9485f803dba07402045f16ec73a159d63a9afb67f6b02b1f8a48fcc"
