"""The bundled example trials are exactly what the generator writes (byte for byte)."""

from __future__ import annotations

from pathlib import Path

from pipeline.settings import load_settings
from pipeline.synth.trials import SynthOptions, generate_trials

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "trials"


def test_bundled_examples_regenerate_byte_identically(tmp_path):
    folders = generate_trials(6, 2013, tmp_path, options=SynthOptions(), settings=load_settings())
    generated = {p.relative_to(tmp_path) for f in folders for p in f.rglob("*") if p.is_file()}
    bundled = {p.relative_to(EXAMPLES) for p in EXAMPLES.rglob("*") if p.is_file()} - {
        Path("README.md")
    }
    assert generated == bundled
    for relative in sorted(generated):
        assert (tmp_path / relative).read_bytes() == (EXAMPLES / relative).read_bytes(), relative


def test_bundled_examples_are_small():
    total = sum(p.stat().st_size for p in EXAMPLES.rglob("*") if p.is_file())
    assert total < 3_000_000
