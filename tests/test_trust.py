"""Trust and failure (issue 35): nothing in a run folder runs code, one writer per folder, crash-safe model folders,
no path out of a run, and every bad input a one-line error."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from redgraf_env.agents import load
from redgraf_env.io import FolderBusyError, publish_folder, settle_folder, staging, write_checksums, writer
from redgraf_env.train.cli import main

pytestmark = pytest.mark.slow  # the fixtures train

SMALL = ["--set", "n_envs=4", "--set", "eval.episodes=2", "--set", "eval.steps=20", "--no-progress"]
OFF_POLICY = ["--set", "hyperparams.learning_starts=32", "--set", "hyperparams.buffer_size=2000"]
OFF_POLICY += ["--set", "hyperparams.gradient_steps=1", "--set", "hyperparams.batch_size=32"]


class Payload:
    """Unpickling it creates ``path``: the marker that code from a file ran."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (self.path,))


def train_args(out: Path, algo: str, timesteps: int, *extra: str) -> list[str]:
    more = OFF_POLICY if algo != "ppo" else []
    return ["train", "--algo", algo, "--timesteps", str(timesteps), "--out", str(out), *SMALL, *more, *extra]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """One small run per SB3 algorithm, with best/, final/ and two checkpoints."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for algo in ("ppo", "sac", "td3"):
        out[algo] = root / algo
        assert main(train_args(out[algo], algo, 256, "--set", "checkpoint_freq=128", "--set", "eval.freq=128")) == 0
    return out


def poison_zip(path: Path, marker: Path, tensors: bool) -> None:
    """Every pickled entry of SB3's zip (and added ones) replaced by the payload; with ``tensors``, a .pth member
    becomes a pickle that would run the payload too."""
    blob = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    for key, value in list(data.items()):
        if isinstance(value, dict) and ":serialized:" in value:
            data[key] = {**value, ":serialized:": blob}
    data["added"] = {":type:": "<class 'x'>", ":serialized:": blob}
    data["action_noise"] = {":type:": "<class 'x'>", ":serialized:": blob}
    members["data"] = json.dumps(data).encode()
    if tensors:
        members["pytorch_variables.pth"] = pickle.dumps(Payload(marker))
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def poison_npz(path: Path, marker: Path) -> None:
    """An object array holding the payload beside the file's arrays."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["payload"] = np.array([Payload(marker)], dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def poison(folder: Path, marker: Path, everything: bool) -> None:
    """The payload in SB3's pickled entries of every model.zip of a model folder (and its best/ copy); with
    ``everything``, in its tensors and every .npz too; checksums refreshed to match."""
    for path in sorted(folder.rglob("*")):
        if path.name == "model.zip":
            poison_zip(path, marker, everything)
        elif path.suffix == ".npz" and everything:
            poison_npz(path, marker)
    for sub in {p.parent for p in folder.rglob("checksums.json")}:
        write_checksums(sub)


def every_folder(run: Path) -> list[Path]:
    return [run / "best", run / "final", *sorted((run / "checkpoints").glob("step-*"))]


@pytest.mark.parametrize("everything", [False, True], ids=["pickled-entries", "every-file"])
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_loading_a_poisoned_run_never_runs_its_payload(runs, tmp_path, algo, everything, monkeypatch):
    """Item 1: a payload in every pickled entry of SB3's zips (those entries are never read: every path still loads),
    or in every saved file (tensors and npz refuse it in one line), loaded through agents.load (every folder),
    --resume, clone.run and the benchmark's scoring: no marker file."""
    import redgraf_env.train.scoring as bm

    run = tmp_path / "run"
    shutil.copytree(runs[algo], run)
    marker = tmp_path / "marker"
    for folder in every_folder(run):
        poison(folder, marker, everything)
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["payload"] = "!!python/object/apply:os.system ['touch marker']"  # a string: safe_load builds no object
    (run / "config.yaml").write_text(
        yaml.safe_dump(config) + f"evil: !!python/object/apply:pathlib.Path.touch ['{marker}']\n"
    )
    with pytest.raises(Exception, match=r"config\.yaml"):  # the tag is refused, not executed
        load(run, which="final")
    (run / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in config.items() if k != "payload"}))
    for which in ("best", "final", *(f"checkpoints/{p.name}" for p in (run / "checkpoints").glob("step-*"))):
        try:
            load(run, which=which)
        except Exception as err:  # refused: a one-line ConfigurationError naming the file
            assert everything and type(err).__name__ == "ConfigurationError" and "\n" not in str(err), err
        assert not marker.exists(), which
    for argv in (
        ["train", "--resume", "--timesteps", "384", "--out", str(run), "--no-progress"],
        train_args(tmp_path / "clone", "ppo", 64, "--set", f"clone.run={run}", "--set", "clone.which=final"),
    ):
        try:
            assert main(argv) == 0
        except SystemExit as stop:
            assert everything and stop.code == 2 and "\n" not in str(stop), stop
        assert not marker.exists(), argv
    monkeypatch.setattr(bm, "evaluation_scenarios", lambda task: [])  # the loading is what is tested
    try:
        bm.evaluate_runs(run, "CWTM-paper-v1")
    except Exception as err:
        assert everything and type(err).__name__ == "ConfigurationError", err
    assert not marker.exists()


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_unmodified_runs_load_with_cloudpickle_disabled(runs, monkeypatch, algo):
    """Item 2: no algorithm's run unpickles anything when loaded (TD3's action noise and TrainFreq included)."""
    import stable_baselines3.common.save_util as save_util

    def refuse(*args, **kwargs):
        raise AssertionError("a pickle was executed")

    monkeypatch.setattr(save_util.cloudpickle, "loads", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    for folder in every_folder(runs[algo]):
        assert load(runs[algo], which=str(folder.relative_to(runs[algo]))) is not None


def test_a_second_writer_is_refused_naming_the_first(tmp_path):
    """Item 2: the folder is held from before the "holds a run" check; a second process gets a one-line refusal
    with the holder's pid; a holder that died leaves no block, and the next writer says so."""
    folder = tmp_path / "run"
    code = (
        "import sys, time; from redgraf_env.io import writer\n"
        "with writer(sys.argv[1], 'redgraf train'):\n    print('held', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusyError, match=f"pid {holder.pid}"), writer(folder):
            pass
        with pytest.raises(SystemExit, match=f"being written by redgraf train pid {holder.pid}") as stop:
            main(train_args(folder, "ppo", 64))
        assert stop.value.code == 2 and not folder.exists()  # refused before anything was written
        for argv in (
            ["stress", "--out", str(folder), "--algorithms", "cwtm"],
            ["frontier", "--out", str(folder), "--kappa", "2", "--alpha-fraction", "1", "--algorithms", "cwtm"],
            ["benchmark", "--quick", "--out", str(folder)],
            ["tune", "--task", "CWTM-paper-v1", "--out", str(folder), "--trials", "1"],
        ):
            with pytest.raises(SystemExit, match="being written by"):
                main(argv)
    finally:
        holder.kill()
        holder.wait()
    with writer(folder) as stale:  # the kernel released the dead holder's lock
        assert stale is not None and str(holder.pid) in stale


def test_two_trainings_started_together_never_mix(tmp_path):
    """Item 2, as the probe found it: two `redgraf train` into one fresh --out; one runs, the other is refused."""
    out = tmp_path / "run"
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "redgraf_env.train.cli", *train_args(out, "ppo", 128), "--algorithm", alg],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for alg in ("cwtm", "sdfd")
    ]
    results = [(p.wait(timeout=600), p.stderr.read()) for p in procs]
    assert sorted(code for code, _ in results) == [0, 2], results
    refused = next(err for code, err in results if code == 2)
    assert "being written by" in refused or "already holds a run" in refused
    config = yaml.safe_load((out / "config.yaml").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["algorithm"] == config["algorithm"]


STEPS = ("after the new version is complete", "after the old one is renamed aside", "after the new one is in place")


@pytest.mark.parametrize("crash", range(len(STEPS)))
def test_a_crash_at_every_step_of_a_swap_leaves_one_complete_folder(tmp_path, monkeypatch, crash):
    """Item 3: fault injection at each rename of ``publish_folder`` (and before it); ``settle_folder`` then restores
    the old folder or the new one, complete."""
    folder = tmp_path / "final"
    folder.mkdir()
    (folder / "model.zip").write_text("old")
    write_checksums(folder)
    tmp = staging(folder)
    (tmp / "model.zip").write_text("new")
    write_checksums(tmp)
    calls = {"n": 0}
    real = os.replace

    def replace(src, dst):
        if calls["n"] == crash:
            raise KeyboardInterrupt("killed")
        calls["n"] += 1
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    real_rmtree = shutil.rmtree
    monkeypatch.setattr(
        shutil,
        "rmtree",
        lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt) if crash == 2 else real_rmtree(*a, **k),
    )
    with pytest.raises(KeyboardInterrupt):
        publish_folder(tmp, folder)
    monkeypatch.setattr(os, "replace", real)
    monkeypatch.setattr(shutil, "rmtree", real_rmtree)
    settle_folder(folder)
    assert (folder / "model.zip").read_text() in ("old", "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["final"]


def test_an_incomplete_new_version_is_rolled_back(tmp_path):
    folder = tmp_path / "best"
    folder.mkdir()
    (folder / "model.zip").write_text("old")
    write_checksums(folder)
    tmp = staging(folder)
    (tmp / "model.zip").write_text("half")  # killed before its checksums: incomplete
    os.replace(folder, folder.with_name(".best.old"))  # and the old one renamed aside
    settle_folder(folder)
    assert (folder / "model.zip").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best"]


def test_resume_and_load_finish_a_swap_a_kill_interrupted(runs, tmp_path, capsys):
    """Item 3 through the commands: final/ renamed aside with its replacement ready (a kill between the two renames);
    `--resume` of the finished run and `load(run, which="final")` both see a complete final/."""
    run = tmp_path / "run"
    shutil.copytree(runs["ppo"], run)
    os.replace(run / "final", run / ".final.old")
    shutil.copytree(run / ".final.old", run / ".final.tmp")
    assert load(run, which="final") is not None
    assert (run / "final" / "model.zip").exists() and not (run / ".final.old").exists()
    shutil.rmtree(run / "final")  # a kill after the end checkpoint, before final/ was written
    assert main(["train", "--resume", "--out", str(run), "--no-progress"]) == 0
    assert "nothing to do" in capsys.readouterr().out and (run / "final" / "model.zip").exists()


def test_resume_follows_no_symlink_out_of_the_run(runs, tmp_path, capsys):
    """Item 4: a checkpoint that is a link into another run is not loaded; nor is a model file that is a link."""
    run, other = tmp_path / "run", tmp_path / "other"
    shutil.copytree(runs["ppo"], run)
    shutil.copytree(runs["sac"], other)
    ckpts = run / "checkpoints"
    for p in ckpts.glob("step-*"):
        shutil.rmtree(p)
    target = sorted((other / "checkpoints").glob("step-*"))[-1]
    (ckpts / target.name).symlink_to(target)
    (ckpts / "latest").write_text(target.name)
    with pytest.raises(SystemExit, match="damaged") as stop:
        main(["train", "--resume", "--timesteps", "512", "--out", str(run), "--no-progress"])
    assert stop.value.code == 2 and "symbolic link" in capsys.readouterr().out
    (run / "final" / "model.zip").unlink()
    (run / "final" / "model.zip").symlink_to(other / "final" / "model.zip")
    with pytest.raises(Exception, match="symbolic link"):
        load(run, which="final")


def corrupt_npz(tmp_path: Path) -> dict[str, Path]:
    files = {"empty": b"", "truncated": None, "text": b"not a zip"}
    out = {}
    from redgraf_env.instance import save_instance
    from redgraf_env.scenario import make_scenario

    good = save_instance(make_scenario("paper", seed=44), tmp_path / "good.npz")
    files["truncated"] = good.read_bytes()[:300]
    for name, content in files.items():
        out[name] = tmp_path / f"{name}.npz"
        out[name].write_bytes(content)
    out["object"] = tmp_path / "object.npz"
    np.savez(out["object"], adjacency=np.array([{"a": 1}], dtype=object), byzantine=np.array([0]))
    return out


def one_line(argv: list[str], match: str, code: int = 2) -> None:
    with pytest.raises(SystemExit, match=match) as stop:
        main(argv)
    assert stop.value.code == code and "\n" not in str(stop.value), str(stop.value)


def test_bad_instance_files_are_one_line_errors(tmp_path):
    """Item 5: empty, truncated, non-zip and object-array .npz files, in every command and in the envs."""
    import redgraf_env
    from redgraf_env.errors import ConfigurationError

    for name, path in corrupt_npz(tmp_path).items():
        match = "object arrays" if name == "object" else "not a readable .npz"
        for argv in (
            ["attack", "--instance", str(path), "--episodes", "1", "--steps", "2"],
            ["graph", "--instance", str(path)],
            ["reproduce", "--instance", str(path), "--rounds", "1", "--steps", "2", "--out", str(tmp_path / "r")],
            ["compare", "--instance", str(path), "--episodes", "1", "--steps", "2"],
            ["stress", "--instance", str(path), "--out", str(tmp_path / f"s-{name}")],
            train_args(tmp_path / f"t-{name}", "ppo", 64, "--instance", str(path)),
        ):
            one_line(argv, match)
        with pytest.raises(ConfigurationError, match=match):
            redgraf_env.parallel_env(instance=str(path))
    assert not list(tmp_path.glob("t-*")) and not list(tmp_path.glob("s-*"))  # failed starts leave nothing


@pytest.mark.parametrize(
    ("setting", "match"),
    [
        ("hyperparams.learning_rate=abc", "learning_rate must be a finite number > 0"),
        ("hyperparams.learning_rate=.nan", "learning_rate must be a finite number > 0"),
        ("hyperparams.batch_size=0", "batch_size must be an integer >= 1"),
        ("hyperparams.n_steps=-5", "n_steps must be an integer >= 1"),
        ("hyperparams.policy_kwargs.net_arch=[-1]", "net_arch must list layer widths"),
        ("eval.episodes=0", "eval.episodes must be an integer >= 1"),
        ("eval.freq=-5", "eval.freq must be an integer >= 1"),
        ("checkpoint_freq=0", "checkpoint_freq must be an integer >= 1"),
        ("env=5", "'env' must be a mapping"),
        ("clone.run=/nonexistent", "not a run folder"),
    ],
)
def test_bad_settings_are_one_line_errors_before_anything_is_written(tmp_path, setting, match):
    """Items 5, 8 and 9: values SB3 would reject late (or train on as NaN), a frequency that spins or evaluates at
    every step: refused up front, and the failed start leaves no folder behind."""
    out = tmp_path / "run"
    one_line(train_args(out, "ppo", 64, "--set", setting), match)
    assert not out.exists()


def test_bad_run_files_on_resume_are_one_line_errors(runs, tmp_path):
    """Item 5: a corrupt config.yaml or best/eval.json on --resume; a corrupt benchmark.json."""
    run = tmp_path / "run"
    shutil.copytree(runs["ppo"], run)
    resume = ["train", "--resume", "--timesteps", "512", "--out", str(run), "--no-progress"]
    for best in (run / "best", *(run / "checkpoints").glob("step-*/best")):  # resume rewinds best/ to its copy
        (best / "eval.json").write_text("{not json")
        write_checksums(best)
    one_line(resume, "eval.json is not a readable evaluation record")
    for text in ("algo: [", "- a list", "\x00\xff"):
        (run / "config.yaml").write_text(text)
        one_line(resume, r"config\.yaml")
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "benchmark.json").write_text("{truncated")
    one_line(["benchmark", "--quick", "--out", str(bench)], "benchmark.json is not readable JSON")


def test_conflicting_flags_on_resume_are_refused_naming_the_recorded_values(runs, tmp_path):
    """Item 8: --resume continues the recorded run; another filter, learner, seed, --set or --instance is refused."""
    run = tmp_path / "run"
    shutil.copytree(runs["ppo"], run)
    resume = ["train", "--resume", "--out", str(run), "--no-progress"]
    one_line([*resume, "--algorithm", "sdfd"], r"algorithm='sdfd' \(recorded: 'cwtm'\)")
    one_line([*resume, "--algo", "sac"], r"algo='sac' \(recorded: 'ppo'\)")
    one_line([*resume, "--seed", "3"], r"seed=3 \(recorded: 0\)")
    one_line([*resume, "--allow-weak-graph"], r"robustness_check='warn' \(recorded: 'strict'\)")
    one_line([*resume, "--set", "n_envs=2"], "drop --config, --set and --overwrite")
    one_line([*resume, "--instance", str(tmp_path / "x.npz")], "instance=")
    assert main([*resume, "--algorithm", "cwtm", "--seed", "0"]) == 0  # the recorded values themselves are fine


def test_the_evaluation_schedule_after_resume_is_the_uninterrupted_one(tmp_path):
    """Item 8/12: a run killed after its checkpoint (its later evaluations and best/ are from a dead timeline) and
    resumed evaluates at the steps of the uninterrupted run, with no duplicate rows, and keeps the same best/."""
    every = ["--set", "checkpoint_freq=96", "--set", "eval.freq=64", "--set", "hyperparams.n_steps=8"]
    every += ["--set", "hyperparams.batch_size=32"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main(train_args(whole, "ppo", 256, *every)) == 0
    assert main(train_args(cut, "ppo", 256, *every)) == 0
    ckpts = cut / "checkpoints"
    first = sorted(p for p in ckpts.glob("step-*"))[0]
    (ckpts / "latest").write_text(first.name)  # as if killed right after this checkpoint
    for p in sorted(ckpts.glob("step-*"))[1:]:
        shutil.rmtree(p)
    with open(cut / "evaluations.jsonl", "a") as fh:  # a row the kill cut short
        fh.write('{"timesteps": 9')
    assert main(["train", "--resume", "--out", str(cut), "--no-progress"]) == 0
    rows = lambda run: [json.loads(line)["timesteps"] for line in (run / "evaluations.jsonl").read_text().splitlines()]  # noqa: E731
    assert rows(cut) == rows(whole) and len(set(rows(cut))) == len(rows(cut))
    best = lambda run: json.loads((run / "best" / "eval.json").read_text())  # noqa: E731
    assert best(cut) == best(whole)


def test_divergence_is_a_failure_naming_the_step(monkeypatch):
    """Item 7: a step size outside the domain is refused up front (alpha L~ >= 2), as is an x0 of 1e300; a run that
    diverges anyway (here: the up-front check switched off) stops with a one-line error and exit 1."""
    from dataclasses import replace

    import redgraf_env.scenario as scenario_module
    from redgraf_env.errors import ConfigurationError

    one_line(["attack", "--scenario", "tight", "--scenario-option", "alpha_fraction=1e308"], "alpha L~")
    sc = scenario_module.make_scenario("paper", seed=44)
    with pytest.raises(ConfigurationError, match=r"alpha L~ = .* >= 2"):
        sc.with_alpha(1e300)
    with pytest.raises(ConfigurationError, match="beyond"):
        replace(sc, x0=np.full((1, sc.n, sc.d), 1e300))
    monkeypatch.setattr(scenario_module, "STABLE_STEP", np.inf)
    argv = ["attack", "--scenario", "tight", "--scenario-option", "alpha_fraction=50", "--attack", "none"]
    one_line([*argv, "--episodes", "1", "--steps", "200"], "diverged at step", code=1)


def test_output_paths_are_checked_before_any_computation(tmp_path, capsys):
    """Item 8/12: unwritable outputs are refused before anything runs."""
    afile = tmp_path / "afile"
    afile.write_text("")
    one_line(
        ["tune", "--task", "CWTM-paper-v1", "--write", str(afile / "x.yaml"), "--out", str(tmp_path / "t")],
        "is a file, not a folder",
    )
    one_line(["benchmark", "--calibrate", "--reference-out", str(afile / "x.json")], "is a file, not a folder")
    one_line(["attack", "--json", "/proc/x/y.json"], "not writable")
    one_line(["train", "--out", "/proc/x"], "not writable")
    with pytest.raises(SystemExit) as stop:  # argparse's own usage error
        main(["stress", "--scenario", "paper,paper", "--out", str(tmp_path / "s")])
    assert stop.value.code == 2 and "give distinct named scenarios" in capsys.readouterr().err
    assert not (tmp_path / "t").exists() and not (tmp_path / "s").exists()


def test_concurrent_tune_workers_on_a_fresh_storage_all_run(tmp_path):
    """Item 9: Optuna's schema race on a fresh sqlite storage is retried; every worker opens the study."""
    code = (
        "import sys; from redgraf_env.train.tune import open_study, _pruner\n"
        "s = open_study(sys.argv[1], 'race', 0, _pruner('none')); print(s.study_name)\n"
    )
    url = f"sqlite:///{tmp_path / 'tune.db'}"
    procs = [
        subprocess.Popen([sys.executable, "-c", code, url], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    one_line(
        ["tune", "--task", "CWTM-paper-v1", "--storage", "nosuch://x", "--out", str(tmp_path / "t")],
        "--storage 'nosuch://x'",
    )


def test_frozen_tasks_are_frozen_in_every_view():
    """Item 10: an option beside a task id is refused through every constructor; an unknown keyword too."""
    import gymnasium
    import pettingzoo

    import redgraf_env
    from redgraf_env.errors import ConfigurationError

    task = "redgraf_env/SDFD-paper-v1"
    for build in (
        lambda: gymnasium.make(task, algorithm="cwtm"),
        lambda: gymnasium.make(task, horizon=7),
        lambda: gymnasium.make_vec(task, num_envs=2, vectorization_mode="vector_entry_point", horizon=7),
        lambda: pettingzoo.make("parallel", task, algorithm="cwtm"),
        lambda: redgraf_env.parallel_env(task="SDFD-paper-v1", algorithm="sdfd"),
        lambda: redgraf_env.make_vec_env(2, task="SDFD-paper-v1", algorithm="cwtm"),
        lambda: redgraf_env.make_vec_env(2, task="SDFD-paper-v1", scenario="paper"),
    ):
        with pytest.raises(ConfigurationError, match="SDFD-paper-v1 freezes"):
            build()
    with pytest.raises(ConfigurationError, match="unknown environment options"):
        gymnasium.make("redgraf_env/REDGRAF-v1", bogus=1)
    env = gymnasium.make(task)
    assert env.unwrapped.options.algorithm == "sdfd"
    vec = gymnasium.make_vec(task, num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.options.algorithm == "sdfd" and vec.options.horizon == 100


def test_a_bare_string_is_an_attack_name_never_a_folder(tmp_path, monkeypatch):
    """Item 12: `evaluate_runs("random", ...)` plays the random attack even beside a folder named random."""
    import redgraf_env.train.scoring as bm

    monkeypatch.chdir(tmp_path)
    (tmp_path / "random").mkdir()
    assert bm._attack("random").name == "random"
    with pytest.raises(Exception, match="no run folder"):
        bm._attack("run:nosuch")


def test_instance_arrays_are_type_checked(tmp_path):
    """Item 6: an adjacency of strings (read as a complete graph before), or of values other than 0/1, and complex
    Q / b (their imaginary part dropped before) are refused, naming the key."""
    from redgraf_env.errors import ConfigurationError
    from redgraf_env.instance import from_arrays, load_instance, save_instance
    from redgraf_env.scenario import make_scenario

    sc = make_scenario("paper", seed=44)
    path = save_instance(sc, tmp_path / "good.npz")
    with np.load(path) as data:
        good = {k: data[k] for k in data.files}
    for key, value, match in (
        ("adjacency", good["adjacency"].astype(str), "adjacency must hold booleans or 0/1"),
        ("adjacency", good["adjacency"] * 2.5, "with other values"),
        ("Q", good["Q"] + 1j, "Q must hold"),
        ("b", good["b"].astype(complex), "b must hold"),
        ("alpha", np.array("0.04"), "alpha must hold"),
    ):
        np.savez(tmp_path / "bad.npz", **{**good, key: value})
        with pytest.raises(ConfigurationError, match=match):
            load_instance(tmp_path / "bad.npz")
    with pytest.raises(ConfigurationError, match="Q must hold"):
        from_arrays(sc.graph.adjacency, np.flatnonzero(sc.byzantine), good["Q"] + 0j, good["b"], 0.04)


def test_missing_extras_and_memory_are_one_line_errors(tmp_path):
    """Item 5: `--engine ray` without ray refuses before claiming the folder; a batch that cannot fit in memory."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        one_line(["benchmark", "--quick", "--engine", "ray", "--out", str(tmp_path / "b")], "ray extra")
        assert not (tmp_path / "b").exists()
    one_line(["bench", "--batch", "10000000000", "--algorithms", "cwtm", "--repeats", "1"], "out of memory", code=1)
