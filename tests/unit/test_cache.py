"""The on-disk cache of precomputed arrays (trimopt.cache) and the symbolic VLM's use of it."""

from types import SimpleNamespace

import numpy as np
import pytest
from helpers import MODELS

from trimopt import cache
from trimopt.aero.vlm_model import SymbolicVLM
from trimopt.case import load_case


@pytest.fixture
def cache_on(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("TRIMOPT_CACHE_DIR", str(folder))
    return folder


@pytest.fixture(scope="module")
def transport():
    aero = load_case(MODELS / "cases" / "transport_cruise_6dof.toml").model.aero.inner
    return aero.lattice, aero.reference


def test_cache_folder_from_the_environment(monkeypatch, tmp_path):
    for off in ("off", "0", "", "None"):
        monkeypatch.setenv("TRIMOPT_CACHE_DIR", off)
        assert cache.cache_dir() is None
    monkeypatch.setenv("TRIMOPT_CACHE_DIR", str(tmp_path))
    assert cache.cache_dir() == tmp_path
    monkeypatch.delenv("TRIMOPT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "trimopt"


def test_key_follows_every_input(transport):
    """The same inputs give the same key; a corner moved by 1e-12 m, another Mach number, another
    control set or other code give another key."""
    lat, ref = transport
    key = cache.fingerprint("k", "code", lat, ref, 0.85, [0, 1])
    assert key == cache.fingerprint("k", "code", lat, ref, 0.85, [0, 1])
    moved = lat.deformed(np.where(np.arange(lat.corners_g.size).reshape(lat.corners_g.shape) == 7, 1e-12, 0.0))
    others = [cache.fingerprint("k", "code", moved, ref, 0.85, [0, 1]),
              cache.fingerprint("k", "code", lat, ref, 0.85 + 1e-15, [0, 1]),
              cache.fingerprint("k", "code", lat, ref, 0.85, [0]),
              cache.fingerprint("k", "other code", lat, ref, 0.85, [0, 1]),
              cache.fingerprint("j", "code", lat, ref, 0.85, [0, 1])]
    assert len({key, *others}) == 6


def test_key_of_a_lattice_is_its_arguments(transport):
    """A lattice's key hashes the fields it was built from, not the arrays derived from them on construction
    (fields marked ``derived``: 22, among them mid_g and normal_g): a changed derived array keeps the key, a
    changed argument (a camber slope) does not; and every field that is not derived is an argument."""
    import copy
    import dataclasses

    lat, _ = transport
    derived = [f.name for f in dataclasses.fields(lat) if f.metadata.get("derived")]
    assert len(derived) == 22 and {"mid_g", "normal_g", "strip_area"} <= set(derived)
    assert all(f.init for f in dataclasses.fields(lat) if not f.metadata.get("derived"))
    key = cache.fingerprint("k", "code", lat)
    other = copy.copy(lat)
    object.__setattr__(other, "mid_g", lat.mid_g + 1.0)
    assert cache.fingerprint("k", "code", other) == key
    object.__setattr__(other, "camber_slope", lat.camber_slope + 1e-9)
    assert cache.fingerprint("k", "code", other) != key


def test_source_hash_changes_with_the_text(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("x = 1\n")
    h = cache.source_hash(SimpleNamespace(__file__=str(a)))
    b.write_text("x = 2\n")
    assert h != cache.source_hash(SimpleNamespace(__file__=str(b)))


def test_round_trip_is_bit_for_bit_and_atomic(cache_on):
    arrays = {"Q": np.random.default_rng(0).normal(size=(5, 7)), "n": np.array(3), "idx": np.arange(4)}
    assert cache.load("entry") is None
    assert cache.store("entry", arrays)
    back = cache.load("entry")
    assert set(back) == set(arrays)
    for name, a in arrays.items():
        assert back[name].dtype == a.dtype and np.array_equal(back[name], a)
    assert [p.name for p in cache_on.iterdir()] == ["entry.npz"]  # no temporary file left


def test_unwritable_or_off_cache_is_skipped(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("TRIMOPT_CACHE_DIR", str(blocker / "cache"))
    assert cache.store("entry", {"a": np.zeros(2)}) is False and cache.load("entry") is None
    monkeypatch.setenv("TRIMOPT_CACHE_DIR", "off")
    assert cache.store("entry", {"a": np.zeros(2)}) is False and cache.load("entry") is None


def test_least_recently_used_entries_go_first(cache_on, monkeypatch):
    """Over MAX_BYTES the least recently used entry goes: loading an entry counts as a use."""
    import os

    a = {"a": np.zeros(1000)}  # ~8.3 kB per entry
    for i, name in enumerate(("old", "used", "new")):
        cache.store(name, a)
        os.utime(cache_on / f"{name}.npz", (1000.0 + i, 1000.0 + i))
    cache.load("old")  # now the most recently used
    size = (cache_on / "old.npz").stat().st_size
    monkeypatch.setattr(cache, "MAX_BYTES", 3 * size + size // 2)  # room for three
    cache.store("newest", a)
    assert sorted(p.stem for p in cache_on.glob("*.npz")) == ["new", "newest", "old"]


def test_symbolic_vlm_from_the_cache_equals_the_computed_one(cache_on, transport):
    """Reference: the model computed without the cache. From the cache the coefficients and their Jacobian
    are bit-identical, the influence system is built only when asked for, and a second Mach number is
    computed afresh."""
    lat, ref = transport
    first = SymbolicVLM(lat, ref, mach=0.85)
    second = SymbolicVLM(lat, ref, mach=0.85)
    assert not first.from_cache and second.from_cache and second._system is None
    args = ([0.03, 0.01, 0.02, -0.01, 0.005], np.linspace(-0.02, 0.03, len(first.control_names)), 230.0, 0.85)
    f1, f2 = first.function(), second.function()
    assert np.array_equal(np.asarray(f1(*args)), np.asarray(f2(*args)))
    J1, J2 = f1.jacobian(), f2.jacobian()
    out = f1(*args)
    for a, b in zip(J1(*args, out), J2(*args, out)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.array_equal(second.system.A_rows, first.system.A_rows)
    assert not SymbolicVLM(lat, ref, mach=0.6).from_cache


def test_a_read_only_cache_still_serves(cache_on, monkeypatch):
    """An entry that cannot be touched (read-only folder) is still loaded."""
    import os

    cache.store("entry", {"a": np.arange(3.0)})

    def refuse(*args, **kwargs):
        raise PermissionError("read-only")

    monkeypatch.setattr(os, "utime", refuse)
    assert np.array_equal(cache.load("entry")["a"], np.arange(3.0))
