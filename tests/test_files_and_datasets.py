"""Atomic writes (an interrupted save keeps the previous file), equal file modes, dataset checksum
and label checks on load, the periodic message."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from _configs import default_sigint

import hybrid_collision as hc
from hybrid_collision.approximators.features import check_box_periodic
from hybrid_collision.approximators.io import save_approximator
from hybrid_collision.approximators.mlp import MLPApproximator
from hybrid_collision.errors import InputError, ModelFileError
from hybrid_collision.files import atomic_output, atomic_write_text, save_figure, state_digest
from hybrid_collision.jointspace.dataset import JointSpaceDataset, load_dataset, sample_dataset, save_dataset
from hybrid_collision.jointspace.presets import solo12_shoulder
from hybrid_collision.learning import train_pair

HERE = Path(__file__).resolve().parent


def synthetic(n: int, m: int, k: int = 3, seed: int = 0) -> JointSpaceDataset:
    """A dataset laid out and labelled as sample_dataset makes one (bounded box), without a robot."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2.0, 2.0, (n, k))
    surface = rng.uniform(-2.0, 2.0, (m, k))
    witness = surface[rng.integers(0, m, n)]
    flags = rng.random(n) < 0.3
    gap = np.linalg.norm(q - witness, axis=1)
    normal = rng.normal(size=(m, k))
    meta = {"joints": [f"j{i}" for i in range(k)], "box": [[-2.0, 2.0]] * k, "periodic": [False] * k,
            "n_random": n, "n_surface": m, "pair": "synthetic", "seed": seed}
    return JointSpaceDataset(
        q=np.concatenate([q, surface]), d=np.concatenate([np.where(flags, -gap, gap), np.zeros(m)]),
        jacobian=np.concatenate([rng.normal(size=(n, k)), normal]),
        in_collision=np.concatenate([flags, rng.random(m) < 0.5]), witness=np.concatenate([witness, surface]),
        surface=surface, surface_inside=surface - 0.01, surface_outside=surface + 0.01, surface_normal=normal,
        meta=meta,
    )


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


def unnamed_temporaries(folder: Path) -> bool:
    """Whether this system and ``folder``'s file system make unnamed files (Linux's O_TMPFILE,
    named through /proc/self/fd): then atomic_output must use them."""
    if not hasattr(os, "O_TMPFILE") or not Path("/proc/self/fd").is_dir():
        return False
    try:
        os.close(os.open(folder, os.O_TMPFILE | os.O_WRONLY, 0o600))
    except OSError:
        return False
    return True


# ------------------------------------------------------------------------------- atomic writes
def test_atomic_output_failed_block_keeps_previous_file(tmp_path):
    procfs = Path("/proc/self/fd").is_dir()  # where this process's open temporaries can be seen
    target = atomic_write_text(tmp_path / "a.txt", "previous")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with atomic_output(target, suffix=".txt") as fh:
                fh.write(b"half-writ")
                fh.flush()
                assert not procfs or _open_temporaries(os.getpid(), tmp_path) == [9]  # written, not in place
                raise exc
        assert target.read_text() == "previous" and temporaries(tmp_path) == []
        assert _open_temporaries(os.getpid(), tmp_path) == []  # and closed
    with atomic_output(target) as fh:
        fh.write(b"new")
        fh.close()  # a caller may close the file: the content is still put in place
    assert target.read_text() == "new" and temporaries(tmp_path) == []
    assert _open_temporaries(os.getpid(), tmp_path) == []


def test_atomic_output_temporary_is_unnamed_on_linux(tmp_path):
    """On Linux the temporary has no name while it is written (O_TMPFILE): a killed process leaves
    nothing in the folder."""
    if not unnamed_temporaries(tmp_path):
        pytest.skip("no O_TMPFILE here")
    with atomic_output(tmp_path / "a.bin") as fh:
        fh.write(b"x" * 10)
        fh.flush()
        assert os.listdir(tmp_path) == [] and _open_temporaries(os.getpid(), tmp_path) == [10]
    assert (tmp_path / "a.bin").read_bytes() == b"x" * 10 and os.listdir(tmp_path) == ["a.bin"]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # zipfile's __del__ after an interrupt
def test_interrupt_anywhere_in_a_save_is_an_interrupt(tmp_path):
    """A Ctrl-C (SIGALRM from a timer, to the default Ctrl-C handler) at 1500 seeded moments of an
    np.savez through atomic_output: each save ends complete or as KeyboardInterrupt — never as
    the ValueError zipfile raises when closing an archive whose member write was interrupted —
    and the file is the previous one or the new one, with no temporary left."""
    import random

    if not hasattr(signal, "setitimer"):
        pytest.skip("no interval timer here")
    target = tmp_path / "a.npz"
    payload = {f"a{i}": np.arange(300.0) + i for i in range(8)}
    old, new = io_bytes(payload, 0), io_bytes(payload, 1)
    target.write_bytes(old)
    times = []
    for _ in range(21):
        start = time.perf_counter()
        with atomic_output(target) as fh:
            np.savez(fh, v=np.array(1), **payload)
        times.append(time.perf_counter() - start)
    span = 1.5 * sorted(times)[10]  # past the median save: most are interrupted, some complete
    target.write_bytes(old)
    rng = random.Random(5)
    previous = signal.signal(signal.SIGALRM, signal.default_int_handler)
    outcomes = {"complete": 0, "interrupted": 0}
    try:
        for _ in range(1500):
            try:
                signal.setitimer(signal.ITIMER_REAL, rng.uniform(1e-6, span))
                with atomic_output(target) as fh:
                    np.savez(fh, v=np.array(1), **payload)
                signal.setitimer(signal.ITIMER_REAL, 0)
                outcomes["complete"] += 1
            except KeyboardInterrupt:
                signal.setitimer(signal.ITIMER_REAL, 0)
                outcomes["interrupted"] += 1
            assert target.read_bytes() in (old, new) and os.listdir(tmp_path) == ["a.npz"]
            target.write_bytes(old)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert outcomes["interrupted"] > 300 and outcomes["complete"] > 10, outcomes


def io_bytes(payload, v):
    import io

    buf = io.BytesIO()
    np.savez(buf, v=np.array(v), **payload)
    return buf.getvalue()


CHILD = textwrap.dedent("""
    import resource, signal, sys
    sys.path.insert(0, {here!r})
    from test_files_and_datasets import synthetic
    from hybrid_collision.jointspace.dataset import save_dataset
    if {fsize!r}:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG) as on a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, ({fsize!r}, {fsize!r}))
    ds = synthetic({n}, 1000)
    print("ready", flush=True)
    try:
        save_dataset(ds, sys.argv[1])
    except Exception as exc:
        print(f"{{type(exc).__name__}}: {{exc}}", flush=True)
        sys.exit(3)
""")


def _child(target: Path, n: int, fsize: int = 0) -> subprocess.Popen:
    script = CHILD.format(here=str(HERE), fsize=fsize, n=n)
    return subprocess.Popen([sys.executable, "-c", script, str(target)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)


def _open_temporaries(pid: int, folder: Path) -> list[int]:
    """Sizes of the files in ``folder`` that process ``pid`` has open and that are not in place:
    unnamed (O_TMPFILE, seen in /proc as ``folder/#inode (deleted)``) or named temporaries."""
    sizes = []
    fds = Path(f"/proc/{pid}/fd")
    try:
        entries = list(fds.iterdir())
    except (FileNotFoundError, ProcessLookupError):  # the process has ended
        return sizes
    for entry in entries:
        try:
            link = os.readlink(entry)
            if Path(link).parent == folder and (Path(link).name.startswith("#") or ".tmp" in link):
                sizes.append(entry.stat().st_size)
        except (FileNotFoundError, ProcessLookupError):  # closed or ended meanwhile
            pass
    return sizes


def _written(child: subprocess.Popen, folder: Path) -> int:
    """Bytes in the child's temporaries in ``folder`` so far (its open ones, else named ones)."""
    if Path("/proc/self/fd").is_dir():
        return sum(_open_temporaries(child.pid, folder))
    total = 0
    for name in temporaries(folder):
        try:
            total += (folder / name).stat().st_size
        except FileNotFoundError:  # renamed meanwhile
            pass
    return total


def _interrupt_mid_write(target: Path, sig: int) -> tuple[subprocess.Popen, str, list[str], bool]:
    """Start a child saving a large dataset over ``target``; send ``sig`` once its temporary holds
    1 MB. Returns the child, its stderr, the temporaries left just after it ended and whether the
    signal was sent while the temporary held 1 MB."""
    child = _child(target, 2_000_000)  # a ~160 MB file
    assert child.stdout.readline().strip() == "ready"
    deadline = time.monotonic() + 60
    while (written := _written(child, target.parent)) < 2**20 and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.0005)
    reached = written >= 2**20 and child.poll() is None
    child.send_signal(sig)
    _, err = child.communicate(timeout=60)
    return child, err, temporaries(target.parent), reached


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_dataset_save_keeps_previous_file(tmp_path, sig):
    target = save_dataset(synthetic(500, 50, seed=1), tmp_path / "ds.npz")
    before = target.read_bytes()
    for _ in range(5):  # the signal must land while the file is being written
        child, err, left, reached = _interrupt_mid_write(target, sig)
        if sig == signal.SIGINT and ("in _write_npz" in err or "in atomic_output" in err):
            assert "KeyboardInterrupt" in err and left == []  # the temporary is removed
            break
        if sig == signal.SIGKILL and child.returncode == -signal.SIGKILL and reached:
            if unnamed_temporaries(tmp_path):
                assert left == []  # the temporary had no name: nothing is left behind
            else:
                assert all(name.startswith(".ds.npz.") for name in left)  # only a hidden temporary
            break
        target.write_bytes(before)
        for name in left:
            (tmp_path / name).unlink()
    else:
        pytest.fail(f"the signal never arrived during the write (stderr: {err[-500:]})")
    assert child.returncode != 0
    assert target.read_bytes() == before
    assert load_dataset(target).meta["seed"] == 1


def test_write_failing_midway_keeps_previous_file(tmp_path):
    target = save_dataset(synthetic(500, 50, seed=1), tmp_path / "ds.npz")
    before = target.read_bytes()
    child = _child(target, 200_000, fsize=2_000_000)  # the file would be ~17 MB
    out, err = child.communicate(timeout=120)
    assert child.returncode == 3, err
    assert "ModelFileError: cannot write dataset" in out and "ds.npz" in out
    assert target.read_bytes() == before and temporaries(tmp_path) == []


def test_dataset_save_into_a_missing_folder(tmp_path):
    with pytest.raises(ModelFileError, match="cannot write dataset .*check that its folder exists"):
        save_dataset(synthetic(50, 10), tmp_path / "no" / "ds.npz")


def test_figure_saved_atomically(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    png = save_figure(fig, tmp_path / "f.png", dpi=50)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert save_figure(fig, tmp_path / "f.svg").read_text().lstrip().startswith("<?xml")
    assert save_figure(fig, tmp_path / "plain", dpi=50).read_bytes()[:4] == b"\x89PNG"  # no suffix: savefig.format
    assert save_figure(fig, tmp_path / "g.out", format="pdf").read_bytes()[:4] == b"%PDF"
    before = png.read_bytes()
    (tmp_path / "f.data").write_bytes(b"previous")
    with pytest.raises(ValueError, match="data"):
        save_figure(fig, tmp_path / "f.data")
    plt.close(fig)
    assert (tmp_path / "f.data").read_bytes() == b"previous" and png.read_bytes() == before
    assert temporaries(tmp_path) == []


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_written_files_have_one_mode(tmp_path, umask):
    model = hc.load_model("solo12", backend="numpy")
    old = os.umask(umask)
    try:
        files = [
            model.save(tmp_path / "model.npz"),
            save_approximator(model.learned_pairs[0].approximator, tmp_path / "approx.npz"),
            save_dataset(synthetic(50, 10), tmp_path / "ds.npz"),
            atomic_write_text(tmp_path / "t.md", "x"),
        ]
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in files}
    assert modes == {p.name: 0o666 & ~umask for p in files}


# ------------------------------------------------------------------------------- dataset checks
@pytest.fixture(scope="module")
def sampled():
    return sample_dataset(solo12_shoulder(hc.load_robot("solo12"), "FL", 2), 800, 80, seed=3, grid=12, progress=False)


def rewrite(src: Path, dst: Path, change, recompute: bool = True) -> Path:
    """Copy a dataset file with ``change(meta, arrays)`` applied, its checksum recomputed if asked."""
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays.pop("meta")))
    change(meta, arrays)
    if recompute:
        meta["sha256"] = state_digest(meta, arrays)
    with open(dst, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
    return dst


def test_sampled_dataset_carries_a_checksum(sampled, tmp_path):
    path = save_dataset(sampled, tmp_path / "ds.npz")
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays.pop("meta")))
    assert meta["format_version"] == 2 and meta["sha256"] == state_digest(meta, arrays)
    back = load_dataset(path)
    assert "sha256" not in back.meta and back.meta == json.loads(json.dumps(sampled.meta))
    assert save_dataset(back, tmp_path / "again.npz").read_bytes() == path.read_bytes()  # same data, same bytes
    # the fixture has both labels among its random rows, so the tamper cases below can be seen
    flags = sampled.in_collision[: sampled.n_random]
    assert 0 < flags.sum() < flags.size


def _cut_d(meta, a):
    a["d"] = a["d"][:-1].copy()


def _shift_labels(meta, a):
    a["in_collision"] = np.roll(a["in_collision"], 1)


def _clear_labels(meta, a):
    a["in_collision"] = np.zeros_like(a["in_collision"])


def _shift_d(meta, a):
    r = meta["n_random"]
    a["d"][:r] = np.roll(a["d"][:r], 1)


def _clear_grid(meta, a):
    a["grid_in_collision"] = np.zeros_like(a["grid_in_collision"])


def _move_surface(meta, a):
    a["surface"] = a["surface"] + 1e-3


def _periodic_text(meta, a):
    meta["periodic"] = "yes"


@pytest.mark.parametrize("change, words", [
    (_cut_d, r"array 'd' has shape \(879,\), expected \(880,\)"),
    (_shift_labels, "in_collision disagrees with the sign of d on [0-9]+ of the 800 labelled rows"),
    (_clear_labels, "in_collision disagrees with the sign of d"),
    (_shift_d, "in_collision disagrees with the sign of d|is not the distance from q to its witness"),
    (_clear_grid, "in_collision disagrees with the sign of d on [0-9]+ of the 144 grid points"),
    (_move_surface, "rows 800.. of 'q' .* differ from 'surface'"),
    (_periodic_text, "meta periodic must be a list of true/false, one per joint, got 'yes'"),
])
def test_tampered_dataset_refused_even_with_its_checksum_recomputed(sampled, tmp_path, change, words):
    good = save_dataset(sampled, tmp_path / "good.npz")
    bad = rewrite(good, tmp_path / "bad.npz", change)
    with pytest.raises(ModelFileError, match=words) as info:
        load_dataset(bad)
    assert "bad.npz" in str(info.value) and "hybrid-collision sample" in str(info.value)


def test_modified_dataset_fails_its_checksum(sampled, tmp_path):
    good = save_dataset(sampled, tmp_path / "good.npz")

    def nudge(meta, a):
        i = int(np.argmax(np.abs(a["d"])))
        a["d"][i] = np.nextafter(a["d"][i], 2.0 * a["d"][i])  # one ulp away from 0: labels still agree

    bad = rewrite(good, tmp_path / "nudged.npz", nudge, recompute=False)
    with pytest.raises(ModelFileError, match="nudged.npz.*checksum mismatch: the file was modified or damaged.*"
                                             "hybrid-collision sample"):
        load_dataset(bad)
    meta_only = rewrite(good, tmp_path / "meta.npz", lambda m, a: m.__setitem__("seed", 4), recompute=False)
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        load_dataset(meta_only)
    unsigned = rewrite(good, tmp_path / "nosum.npz", lambda m, a: m.pop("sha256"), recompute=False)
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        load_dataset(unsigned)


def test_version_1_files_are_read_and_checked(sampled, tmp_path):
    good = save_dataset(sampled, tmp_path / "good.npz")

    def as_v1(meta, a):
        meta["format_version"] = 1
        meta.pop("sha256")

    old = load_dataset(rewrite(good, tmp_path / "v1.npz", as_v1, recompute=False))
    assert np.array_equal(old.d, sampled.d) and old.meta["format_version"] == 1

    def v1_cleared(meta, a):
        as_v1(meta, a)
        _clear_labels(meta, a)

    with pytest.raises(ModelFileError, match="in_collision disagrees with the sign of d"):
        load_dataset(rewrite(good, tmp_path / "v1bad.npz", v1_cleared, recompute=False))


def test_inconsistent_dataset_is_not_saved(sampled, tmp_path):
    from dataclasses import replace

    cleared = replace(sampled, in_collision=np.zeros_like(sampled.in_collision))
    with pytest.raises(InputError, match="not saved .*in_collision disagrees with the sign of d"):
        save_dataset(cleared, tmp_path / "x.npz")
    with pytest.raises(InputError, match="array 'jacobian' has shape"):
        save_dataset(replace(sampled, jacobian=sampled.jacobian[:, :1]), tmp_path / "x.npz")
    assert not (tmp_path / "x.npz").exists() and temporaries(tmp_path) == []


# ------------------------------------------------------------------------------- periodic
@pytest.mark.parametrize("value", ["yes", True, 1, [1, 0, 1], ["yes", "no", "yes"], [True, None, False]])
def test_periodic_must_be_a_list_of_booleans(value):
    message = "periodic must be a list of true/false, one per joint"
    with pytest.raises(InputError, match=message):
        check_box_periodic(value, [[-np.pi, np.pi]] * 3)
    with pytest.raises(InputError, match=message):
        MLPApproximator((4,), periodic=value)
    assert check_box_periodic(np.array([True, False]), [[-np.pi, np.pi], [0.0, 1.0]])[0] == (True, False)


def test_periodic_text_in_a_dataset_meta(tmp_path):
    from dataclasses import replace

    ds = synthetic(200, 40, k=2)
    bad = replace(ds, meta={**ds.meta, "periodic": "no"})
    message = "the dataset's periodic must be a list of true/false, one per joint, got 'no'"
    with pytest.raises(InputError, match=message):
        train_pair(bad, "mlp", {"hidden": [4], "max_iter": 5}, calibration={"search": False})
    with pytest.raises(InputError, match="meta periodic must be a list of true/false"):
        save_dataset(bad, tmp_path / "bad.npz")
