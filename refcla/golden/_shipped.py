"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.

Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden
verify`` checks the shipped manifest against it, so that editing the case files
together with their manifest is caught (docs/decisions.md#GK4).
"""

SHIPPED_MANIFEST_SHA256 = "5d83229dbd98616b05513f7e75de266c654c13ede7cfc3fd617bbc12cc277fee"
