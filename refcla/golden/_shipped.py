"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.

Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden
verify`` checks the shipped manifest against it, so that editing the case files
together with their manifest is caught (docs/decisions.md#GK4).
"""

SHIPPED_MANIFEST_SHA256 = "49aecca6a05bd348109a04d350d134cec60ef835d42b555c531ec9f74799336b"
