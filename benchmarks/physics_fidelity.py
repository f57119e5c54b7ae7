"""Does the new physics scene keep the task what it is? The scripted teacher in both.

For every object and friction cone, the scripted grasp-and-carry teacher
(benchmarks/recorded_states.TEACHER_PLAN: one plan, no per-object setting) runs
the same seeded episodes in the old scene (`physics=dapg`) and the new default
(or a --candidate change of it);
success rates are set side by side with the binomial standard deviation of
their difference, and the Eq. 10 returns by their quantiles, a two-sample
Kolmogorov-Smirnov test and a histogram per object.

Each (object, cone, scene) result is kept under --out as it finishes, so an
interrupted run resumes where it stopped.

    python benchmarks/physics_fidelity.py --out=results/physics_fidelity
    python benchmarks/physics_fidelity.py --objects=apple --episodes=10 --out=/tmp/fid
    python benchmarks/physics_fidelity.py --candidate=noslip_iterations=0 --episodes=50 \
        --out=results/physics_fidelity_no_noslip
"""

import dataclasses
import json
import os

import numpy as np
from absl import app, flags
from tqdm import tqdm

import recorded_states as rs
from synergy_suite import cli, evaluation, fileio, tasks
from synergy_suite.experts import plans
from synergy_suite.tasks import objects, physics, relocate

_OBJECTS = flags.DEFINE_list("objects", list(objects.NAMES), "Objects to check.")
_EPISODES = flags.DEFINE_integer("episodes", 200, "Episodes per object, cone and scene.")
_CONES = flags.DEFINE_list("cones", ["pyramidal", "elliptic"], "Friction cones to check.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the episodes (the same in both scenes).")
_OUT = flags.DEFINE_string("out", "results/physics_fidelity", "Output folder.")
_CANDIDATE = flags.DEFINE_list(
    "candidate", [], "FIELD=VALUE changes to the default scene's PhysicsOptions: checks a "
    "candidate scene instead of the default, e.g. --candidate=noslip_iterations=0.")
_OLD = "dapg"
_FORMAT = 1


def new_scene(changes):
    """(label, PhysicsOptions) of the scene checked against the old one."""
    options = physics.get(physics.DEFAULT_SCENE)
    if not changes:
        return physics.DEFAULT_SCENE, options
    fields = {f.name: f.type for f in dataclasses.fields(physics.PhysicsOptions)}
    values = {}
    for change in changes:
        name, _, value = change.partition("=")
        if name not in fields or not value:
            raise app.UsageError(f"--candidate: {change!r} is not FIELD=VALUE with a field "
                                 f"of PhysicsOptions ({', '.join(fields)})")
        try:
            values[name] = int(value) if fields[name] in (int, "int") else float(value)
        except ValueError:
            raise app.UsageError(f"--candidate: {change!r}: {value!r} is not a number")
    try:
        options = dataclasses.replace(options, **values)
    except ValueError as e:
        raise app.UsageError(f"--candidate: {e}")
    label = "candidate_" + "_".join(f"{k}{v:g}" for k, v in sorted(values.items()))
    return label, options


def _cell_path(out, name, cone, scene, episodes, seed):
    return os.path.join(out, "runs", f"{name}_{cone}_{scene}_n{episodes}_s{seed}.json")


def run_cell(out, name, cone, scene, options, episodes, seed):
    """Success and returns of the teacher in `options`, labelled `scene` (cached in `out`)."""
    path = _cell_path(out, name, cone, scene, episodes, seed)
    if os.path.exists(path):
        with open(path) as f:
            cached = json.load(f)
        if cached.get("format") == _FORMAT:
            return cached
    env = tasks.load(f"relocate_{name}", seed=seed, physics=options, contact_cone=cone)
    policy = plans.ScriptedRelocatePolicy(env, rs.TEACHER_PLAN)
    result = evaluation.evaluate(env, policy, episodes, progress=False)
    cell = {"format": _FORMAT, "successes": result.successes.tolist(),
            "returns": result.returns.tolist(), "outcomes": result.outcome_counts()}
    fileio.atomic_write(path, json.dumps(cell).encode())
    return cell


def compare(old, new):
    """Success rates, the binomial std of their difference, and the return tests."""
    from scipy import stats

    n = len(old["successes"])
    p_old, p_new = np.mean(old["successes"]), np.mean(new["successes"])
    std = np.sqrt((p_old * (1 - p_old) + p_new * (1 - p_new)) / n)
    difference = p_new - p_old
    within = abs(difference) <= 2 * std if std > 0 else difference == 0
    ks = stats.ks_2samp(old["returns"], new["returns"])
    return {"p_old": p_old, "p_new": p_new, "std": std, "within": bool(within),
            "sigmas": abs(difference) / std if std > 0 else 0.0, "ks_p": ks.pvalue}


def _quantiles(returns):
    q = np.percentile(returns, [10, 50, 90])
    return f"{np.mean(returns):.1f} / {q[0]:.1f} / {q[1]:.1f} / {q[2]:.1f}"


def histograms(rows, new_label, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), 1, figsize=(8, 1.9 * len(rows)), squeeze=False)
    for ax, (label, old, new) in zip(axes[:, 0], rows):
        edges = np.histogram_bin_edges(old["returns"] + new["returns"], bins=30)
        ax.hist(old["returns"], edges, alpha=0.55, label=f"old ({_OLD})")
        ax.hist(new["returns"], edges, alpha=0.55, label=f"new ({new_label})")
        ax.set_ylabel(label, fontsize=8)
    axes[0, 0].legend(fontsize=8)
    axes[0, 0].set_title("Eq. 10 return of the scripted teacher, old and new scene")
    axes[-1, 0].set_xlabel("episode return")
    fig.tight_layout()
    fileio.save_figure(fig, path, dpi=90)


def main(argv):
    del argv
    for cone in _CONES.value:
        relocate.check_contact_cone(cone)
    unknown = sorted(set(_OBJECTS.value) - set(objects.NAMES))
    if unknown:
        raise app.UsageError(f"--objects: unknown {unknown}; known: {', '.join(objects.NAMES)}")
    out, episodes, seed = _OUT.value, _EPISODES.value, _SEED.value
    new_label, new_options = new_scene(_CANDIDATE.value)
    scenes = {_OLD: physics.get(_OLD), new_label: new_options}
    cells = [(name, cone, scene) for cone in _CONES.value for name in _OBJECTS.value
             for scene in (_OLD, new_label)]
    results = {}
    bar = tqdm(cells, desc="fidelity", unit="cell")
    for name, cone, scene in bar:
        bar.set_postfix_str(f"{name} {cone} {scene}")
        results[name, cone, scene] = run_cell(out, name, cone, scene, scenes[scene],
                                              episodes, seed)
    lines = ["# Physics fidelity (generated by benchmarks/physics_fidelity.py)", "",
             f"Command: `python benchmarks/physics_fidelity.py --episodes={episodes} "
             f"--seed={seed} --cones={','.join(_CONES.value)}"
             + ("" if list(_OBJECTS.value) == list(objects.NAMES)
                else f" --objects={','.join(_OBJECTS.value)}")
             + (f" --candidate={','.join(_CANDIDATE.value)}" if _CANDIDATE.value else "")
             + f" --out={out}`  ",
             f"Machine: {rs.machine()}  ",
             f"Scenes: old `{_OLD}` = {physics.get(_OLD)}; new `{new_label}` = {new_options}",
             "", f"The scripted teacher ({rs.TEACHER_PLAN.__class__.__name__} with "
             "gravity_compensation=True, every other field at its default), "
             f"{episodes} episodes per cell, the same initial states in both scenes. "
             "std: the binomial standard deviation of the difference of the two rates, "
             "sqrt((p_old (1 - p_old) + p_new (1 - p_new)) / n). Returns: mean / 10th / "
             "50th / 90th percentile; KS p: two-sample Kolmogorov-Smirnov test of the "
             "return distributions.", "",
             "| object | cone | old success % | new success % | difference / std | "
             "within 2 std | old return | new return | KS p |",
             "|---|---|---|---|---|---|---|---|---|"]
    plot_rows, all_within = [], True
    for cone in _CONES.value:
        for name in _OBJECTS.value:
            old, new = results[name, cone, _OLD], results[name, cone, new_label]
            c = compare(old, new)
            all_within &= c["within"]
            lines.append(
                f"| {name} | {cone} | {100 * c['p_old']:.1f} | {100 * c['p_new']:.1f} | "
                f"{c['sigmas']:.2f} | {'yes' if c['within'] else '**no**'} | "
                f"{_quantiles(old['returns'])} | {_quantiles(new['returns'])} | "
                f"{c['ks_p']:.2f} |")
            plot_rows.append((f"{name}\n{cone}", old, new))
    lines += ["", f"Every object within 2 std: **{'yes' if all_within else 'no'}**.", "",
              "![returns](returns.png)", ""]
    histograms(plot_rows, new_label, os.path.join(out, "returns.png"))
    text = "\n".join(lines)
    fileio.atomic_write(os.path.join(out, "README.md"), text.encode())
    print(text)


if __name__ == "__main__":
    cli.run(main)
