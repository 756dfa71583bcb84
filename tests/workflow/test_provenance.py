"""Library fingerprints: a code change must change the rule's params, so Snakemake reruns the stage."""

from __future__ import annotations

import sys

import pytest

from hands3d.provenance import source_hash


@pytest.fixture
def package(tmp_path, monkeypatch):
    root = tmp_path / "fakepkg"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "stage.py").write_text("X = 1\n")
    (root / "sub" / "__init__.py").write_text("")
    (root / "sub" / "deep.py").write_text("Y = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield root
    for name in [m for m in sys.modules if m.startswith("fakepkg")]:
        del sys.modules[name]


def test_hash_changes_with_the_module_source_only(package):
    before = source_hash(["fakepkg.stage"])
    assert source_hash(["fakepkg.stage"]) == before  # stable
    (package / "sub" / "deep.py").write_text("Y = 2\n")
    assert source_hash(["fakepkg.stage"]) == before  # another module: no rerun
    (package / "stage.py").write_text("X = 2\n")
    assert source_hash(["fakepkg.stage"]) != before


def test_comments_docstrings_and_layout_change_nothing_code_does(package):
    (package / "stage.py").write_text('"""A stage."""\n\ndef f(x):\n    """Twice x."""\n    return 2 * x\n')
    before = source_hash(["fakepkg.stage"])
    (package / "stage.py").write_text('"""A stage, documented\nat length."""\n\n\ndef f(x):  # the only function\n'
                                      '    """Two times x, on two\n    lines."""\n    return (2 *\n            x)\n')
    assert source_hash(["fakepkg.stage"]) == before
    (package / "stage.py").write_text('"""A stage."""\n\ndef f(x):\n    """Twice x."""\n    return 3 * x\n')
    assert source_hash(["fakepkg.stage"]) != before
    (package / "stage.py").write_text('"""A stage."""\n\ndef f(x):\n    """Twice x."""\n    return "2 * x"\n')
    assert source_hash(["fakepkg.stage"]) != before  # a string that is not a docstring is code


def test_package_hash_covers_every_file_below_it(package):
    before = source_hash(["fakepkg"])
    (package / "sub" / "deep.py").write_text("Y = 3\n")
    assert source_hash(["fakepkg"]) != before


def test_order_and_duplicates_do_not_matter(package):
    assert source_hash(["fakepkg.stage", "fakepkg.sub.deep"]) == source_hash(["fakepkg.sub.deep", "fakepkg.stage",
                                                                             "fakepkg.stage"])


def test_unknown_module_is_an_error():
    with pytest.raises(ModuleNotFoundError, match="hands3d.nope"):
        source_hash(["hands3d.nope"])


def test_closure_follows_imports_transitively(package):
    from hands3d.provenance import module_closure

    (package / "stage.py").write_text("from fakepkg.sub import deep\n\ndef f():\n    import fakepkg.helper\n")
    (package / "helper.py").write_text("Z = 1\n")
    (package / "unused.py").write_text("W = 1\n")
    assert module_closure(["fakepkg.stage"]) == ["fakepkg.helper", "fakepkg.stage", "fakepkg.sub", "fakepkg.sub.deep"]


def test_every_stage_fingerprint_covers_the_modules_its_script_imports():
    from pathlib import Path

    from hands3d.provenance import code_fingerprint, imported_modules, module_closure

    script = Path(__file__).resolve().parents[2] / "scripts" / "triangulate_hands.py"
    closure = module_closure(imported_modules(script))
    # the script imports the stage; the stage imports the geometry, and that is covered too
    assert {"hands3d.reconstruction.pipeline", "hands3d.geometry.triangulation", "hands3d.geometry.projection",
            "hands3d.settings"} <= set(closure)
    assert "hands3d.detection.hands" not in closure and "hands3d.association.associate" not in closure
    assert code_fingerprint(script) == code_fingerprint(script)


def test_the_persons_stage_depends_on_neither_the_hand_association_nor_the_reconstruction():
    """The hand detection reads the persons (persons.parquet): a change to code the persons stage depends on reruns
    identify_persons and every session's hand detection jobs (which read the palm pass back from palm_passes/ when
    the persons come out the same). A change to the association or the reconstruction reruns from its own stage on."""
    from pathlib import Path

    from hands3d.provenance import imported_modules, module_closure

    scripts = Path(__file__).resolve().parents[2] / "scripts"
    persons = set(module_closure(imported_modules(scripts / "identify_persons.py")))
    association = set(module_closure(imported_modules(scripts / "associate_hands.py")))
    assert {"hands3d.association.persons", "hands3d.association.body_identity"} <= persons
    assert {"hands3d.association.associate", "hands3d.association.one_per_view",
            "hands3d.association.body_tracks"} <= association
    assert not {m for m in persons if m.startswith("hands3d.reconstruction.")}
    assert not (association - {"hands3d.association.persons", "hands3d.association.body_identity"}) & {
        m for m in persons if m.startswith("hands3d.association.")}
