"""Dataset file: exact round trip, clear errors on damage, same seed → same arrays for any jobs."""

import json
import zipfile

import numpy as np
import pytest

import hybrid_collision as hc
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.jointspace.dataset import FORMAT_VERSION, load_dataset, sample_dataset, save_dataset
from hybrid_collision.jointspace.presets import solo12_shoulder

ARRAYS = ["q", "d", "jacobian", "in_collision", "witness", "surface", "surface_inside", "surface_outside", "surface_normal"]


@pytest.fixture(scope="module")
def solo():
    return hc.load_robot("solo12")


@pytest.fixture(scope="module")
def ds(solo):
    return sample_dataset(solo12_shoulder(solo, "FL", 2), 2000, 200, seed=11, grid=30, progress=False)


def same(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), name


def test_layout(ds):
    n, m = 2200, 200
    assert ds.q.shape == (n, 2) and ds.d.shape == (n,) and ds.jacobian.shape == (n, 2)
    assert ds.in_collision.dtype == bool and ds.surface.shape == (m, 2) and ds.surface_inside.shape == (m, 2)
    assert np.array_equal(ds.q[2000:], ds.surface)
    meta = ds.meta
    for key in ("format_version", "robot", "pair", "bodies_a", "bodies_b", "joints", "box", "periodic", "q_rest",
                "seed", "n_random", "n_surface", "tolerance", "oracle_calls"):
        assert key in meta, key
    assert ds.run["seconds"] > 0 and set(ds.run["timings"]) == {"label_random", "surface", "distance", "grid"}
    assert meta["robot"] == "solo12" and meta["pair"] == "base_link:FL_UPPER_LEG" and meta["joints"] == ["FL_HAA", "FL_HFE"]
    assert meta["oracle_calls"] >= 2000 + 200 + 30 * 30
    assert ds.grid.in_collision.shape == (30, 30) and ds.grid.d.shape == (30, 30)


def test_round_trip(ds, tmp_path):
    path = save_dataset(ds, tmp_path / "ds.data")  # any name, kept as given
    assert path.is_file() and path.name == "ds.data"
    back = load_dataset(path)
    same(ds, back)
    assert back.meta == json.loads(json.dumps(ds.meta))
    assert back.run == {}  # timings are not saved unless asked
    with_run = load_dataset(save_dataset(ds, tmp_path / "run.npz", run_info=True))
    assert with_run.run == ds.run and with_run.meta == back.meta
    for a, b in zip(ds.grid.axes, back.grid.axes):
        assert np.array_equal(a, b)
    assert np.array_equal(ds.grid.in_collision, back.grid.in_collision) and np.array_equal(ds.grid.d, back.grid.d)
    # the file holds no pickled object
    with np.load(path, allow_pickle=False) as npz:
        assert "meta" in npz.files
    # a second write gives the same bytes
    save_dataset(back, tmp_path / "again.npz")
    assert (tmp_path / "again.npz").read_bytes() == path.read_bytes()


def _rewrite(src, dst, change):
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    change(arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)


def test_damaged_files(ds, tmp_path):
    good = save_dataset(ds, tmp_path / "good.npz")
    raw = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "garbage.npz").write_bytes(b"\x00not a dataset" * 50)
    (tmp_path / "empty.npz").write_bytes(b"")
    flipped = bytearray(raw)
    flipped[len(raw) // 3] ^= 0xFF
    (tmp_path / "flipped.npz").write_bytes(bytes(flipped))
    for name in ("trunc", "garbage", "empty", "flipped"):
        with pytest.raises(ModelFileError, match="not a valid joint-space dataset") as info:
            load_dataset(tmp_path / f"{name}.npz")
        assert name in str(info.value)

    def version(a):
        meta = json.loads(str(a["meta"]))
        meta["format_version"] = FORMAT_VERSION + 1
        a["meta"] = np.array(json.dumps(meta))

    _rewrite(good, tmp_path / "v.npz", version)
    with pytest.raises(ModelFileError, match=f"format version {FORMAT_VERSION + 1}"):
        load_dataset(tmp_path / "v.npz")
    _rewrite(good, tmp_path / "nometa.npz", lambda a: a.pop("meta"))
    with pytest.raises(ModelFileError, match="'meta'"):
        load_dataset(tmp_path / "nometa.npz")
    _rewrite(good, tmp_path / "nod.npz", lambda a: a.pop("d"))
    with pytest.raises(ModelFileError, match="missing arrays \\['d'\\]"):
        load_dataset(tmp_path / "nod.npz")
    _rewrite(good, tmp_path / "shape.npz", lambda a: a.__setitem__("jacobian", a["jacobian"][:, :1].copy()))
    with pytest.raises(ModelFileError, match="jacobian"):
        load_dataset(tmp_path / "shape.npz")
    _rewrite(good, tmp_path / "nan.npz", lambda a: a["d"].__setitem__(0, np.nan))
    with pytest.raises(ModelFileError, match="NaN"):
        load_dataset(tmp_path / "nan.npz")
    _rewrite(good, tmp_path / "obj.npz", lambda a: a.__setitem__("meta", np.array([{"x": 1}], dtype=object)))
    with pytest.raises(ModelFileError):
        load_dataset(tmp_path / "obj.npz")
    with pytest.raises(ModelFileError, match="not found"):
        load_dataset(tmp_path / "missing.npz")
    with zipfile.ZipFile(tmp_path / "other.npz", "w") as z:
        z.writestr("x.txt", "hello")
    with pytest.raises(ModelFileError):
        load_dataset(tmp_path / "other.npz")


def test_same_seed_same_file_any_jobs(solo, tmp_path):
    pair = solo12_shoulder(solo, "FL", 3)
    a = sample_dataset(pair, 1500, 150, seed=5, jobs=1, grid=10, progress=False)
    b = sample_dataset(pair, 1500, 150, seed=5, jobs=2, grid=10, chunk_size=256, progress=False)
    same(a, b)
    assert a.meta == b.meta and a.run["jobs"] == 1 and b.run["jobs"] == 2
    assert save_dataset(a, tmp_path / "a.npz").read_bytes() == save_dataset(b, tmp_path / "b.npz").read_bytes()
    c = sample_dataset(pair, 1500, 150, seed=6, jobs=1, progress=False)
    assert not np.array_equal(a.q, c.q)


def test_progress_bar_on_stderr(solo, capsys):
    sample_dataset(solo12_shoulder(solo, "FL", 2), 400, 20, progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "sampling base_link:FL_UPPER_LEG" in err
    sample_dataset(solo12_shoulder(solo, "FL", 2), 400, 20, progress=False)
    assert capsys.readouterr() == ("", "")


@pytest.mark.parametrize(
    "kwargs, words",
    [({"n_random": 0}, "n_random"), ({"n_surface": 0}, "n_surface"), ({"tolerance": -1.0}, "tolerance"),
     ({"tolerance": float("nan")}, "tolerance"), ({"seed": -1}, "seed"), ({"jobs": 0}, "jobs"), ({"grid": 1}, "resolution")],
)
def test_bad_arguments(solo, kwargs, words):
    args = {"pair": solo12_shoulder(solo, "FL", 2), "n_random": 300, "n_surface": 20, "progress": False}
    args.update(kwargs)
    with pytest.raises(InputError, match=words):
        sample_dataset(**args)
