"""Every repository path in one place (no other module of the package spells them), and the default data
folder. Imports nothing from the package, so that every layer can use it."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]
"""The repository (``lib/trafficsmooth/paths.py`` is two levels below it)."""
DEFAULT_DATA_ROOT = REPO_ROOT.parent / "shared" / "data" / "i24"
"""Where the I-24 data is looked for when neither a parameter nor ``$I24_DATA`` says otherwise."""
DATA_DIR = REPO_ROOT / "data"
"""How the data is found and split: the split, the checksums, the calibrated lane-change coefficients."""
SPLITS_FILE = DATA_DIR / "splits.json"
CHECKSUMS_FILE = DATA_DIR / "SHA256SUMS"
MODELS_DIR = REPO_ROOT / "models"
FIGURES_DIR = REPO_ROOT / "figures"
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
OUTPUT_DIR = REPO_ROOT / "output"
"""Scratch outputs that are not committed (executed notebooks, smoke runs, Ray Tune records)."""
