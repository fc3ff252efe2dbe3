"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.

Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden
verify`` checks the shipped manifest against it, so that editing the case files
together with their manifest is caught (docs/decisions.md#GK4).
"""

SHIPPED_MANIFEST_SHA256 = "7b9b19156aa2ae998cc95dff765948a70208539a85a239fa709feb8c158a06ea"
