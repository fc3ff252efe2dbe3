"""The sha256 of the shipped ``data/MANIFEST.json``: generated, do not edit.

Written by ``refcla golden generate --out refcla/golden/data``; ``refcla golden
verify`` checks the shipped manifest against it, so that editing the case files
together with their manifest is caught (docs/decisions.md#GK4). The platform is
the fingerprint of the machine that generated every file (decision G4).
"""

SHIPPED_MANIFEST_SHA256 = "8a921648772453d1bc3095b682083b3ea0c11c45b3166063b7c0efe83f3471fd"
SHIPPED_PLATFORM = (
    "x86_64; NumPy CPU features: AVX AVX2 BMI BMI2 CX16 F16C FMA3 LAHF LZCNT MMX "
    "MOVBE POPCNT SSE SSE2 SSE3 SSE41 SSE42 SSSE3 VAES VPCLMULQDQ X86_V2 X86_V3; "
    "OpenBLAS core: Haswell"
)
