"""Tables and figures of a synergy build: Table 1, the regressor errors, Figures 3 and 4."""

from typing import Dict, List

import numpy as np

from synergy_suite import fileio
from synergy_suite.models import metrics
from synergy_suite.tasks import adroit

PAPER_TABLE1 = {  # z_dim: (CD, EMD) after 3500 iterations, the paper's own data
    4: (0.465e-3, 0.989e-2)}


def _fmt(value):
    return "—" if value is None else f"{value:.4g}"


def table1_markdown(cnf_rows: List[dict], pca_rows: List[dict]) -> str:
    lines = [f"Test reconstruction error, normalized units (EMD: {metrics.EMD_NAME}).", "",
             "| object | model | objective | CD @50 | EMD @50 | iterations | CD end | EMD end "
             "| train s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in cnf_rows:
        early = r.get("early") or {}
        lines.append(f"| {r['object']} | CNF z={r['z_dim']} | {r['objective']} | "
                     f"{_fmt(early.get('chamfer'))} | {_fmt(early.get('emd'))} | "
                     f"{r['iterations']} | {_fmt(r['final']['chamfer'])} | "
                     f"{_fmt(r['final']['emd'])} | {r['train_seconds']:.0f} |")
    for r in pca_rows:
        lines.append(f"| {r['object']} | cloud PCA k={r['components']} | — | — | — | — | "
                     f"{_fmt(r['chamfer'])} | {_fmt(r['emd'])} | — |")
    by_z: Dict[tuple, list] = {}
    for r in cnf_rows:
        by_z.setdefault((r["z_dim"], r["objective"]), []).append(r)
    lines += ["", "Mean over objects:", "", "| model | objective | CD end | EMD end | objects |",
              "|---|---|---|---|---|"]
    for (z, objective), rows in sorted(by_z.items()):
        lines.append(f"| CNF z={z} | {objective} | "
                     f"{np.mean([r['final']['chamfer'] for r in rows]):.4g} | "
                     f"{np.mean([r['final']['emd'] for r in rows]):.4g} | {len(rows)} |")
    if pca_rows:
        lines.append(f"| cloud PCA k={pca_rows[0]['components']} | — | "
                     f"{np.mean([r['chamfer'] for r in pca_rows]):.4g} | "
                     f"{np.mean([r['emd'] for r in pca_rows]):.4g} | {len(pca_rows)} |")
    return "\n".join(lines + curve_markdown(cnf_rows)) + "\n"


def curve_markdown(cnf_rows: List[dict]) -> List[str]:
    """Test CD along training, one row per model that recorded it (none: no lines)."""
    rows = [r for r in cnf_rows if r.get("curve")]
    if not rows:
        return []
    points = sorted({p["iteration"] for r in rows for p in r["curve"]})
    lines = ["", "Test CD along training:", "",
             "| object | model | " + " | ".join(f"@{i}" for i in points) + " |",
             "|---|---|" + "---|" * len(points)]
    for r in rows:
        at = {p["iteration"]: p["chamfer"] for p in r["curve"]}
        lines.append(f"| {r['object']} | CNF z={r['z_dim']} | "
                     + " | ".join(_fmt(at.get(i)) for i in points) + " |")
    return lines


def regressor_markdown(rows: List[dict]) -> str:
    header = "| joint | " + " | ".join(f"{r['object']} z={r['z_dim']}" for r in rows) + " |"
    targets = sorted({r.get("target", "joint_angles") for r in rows})
    lines = [f"Regressor test error per joint, % of the joint's range (paper: < 5 % each); "
             f"R(z) learned the grasps' {' and '.join(t.replace('_', ' ') for t in targets)}.",
             "", header, "|---" * (len(rows) + 1) + "|"]
    for j, name in enumerate(adroit.FINGER_JOINTS):
        lines.append(f"| {name} | " + " | ".join(
            f"{r['per_joint_error_percent'][j]:.2f}" for r in rows) + " |")
    lines.append("| **worst** | " + " | ".join(
        f"**{r['worst_error_percent']:.2f}** ({r['worst_joint']})" for r in rows) + " |")
    lines.append("| MSE (rad²) | " + " | ".join(f"{r['mse']:.2e}" for r in rows) + " |")
    for key, label in REFERENCE_LABELS.items():
        lines.append(f"| worst, {label} | " + " | ".join(_worst_reference(r, key)
                                                      for r in rows) + " |")
    return "\n".join(lines) + "\n"


# regressor.reference_errors, as regressor_markdown names them.
REFERENCE_LABELS = {"mean_pose": "the training grasps' mean pose (a z carrying nothing)",
                    "nearest_clouds": "the nearest training clouds' mean pose (what the "
                                      "clouds carry)"}


def _worst_reference(row, key) -> str:
    errors = row.get("references", {}).get(key)  # rows of older builds have none
    if errors is None:
        return "—"
    return f"{max(errors):.2f} ({adroit.FINGER_JOINTS[int(np.argmax(errors))]})"


def _save(figure, path):
    with fileio.atomic_output(path) as tmp:
        figure.savefig(tmp, format="png", dpi=90)


def figure4(path, rows: List[dict]):
    """Per-joint regressor error (% of range), one bar group per joint."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, axis = plt.subplots(figsize=(11, 3.6))
    width = 0.8 / max(len(rows), 1)
    x = np.arange(len(adroit.FINGER_JOINTS))
    for k, r in enumerate(rows):
        axis.bar(x + k * width, r["per_joint_error_percent"], width,
                 label=f"{r['object']} (z={r['z_dim']})")
    axis.axhline(5.0, color="k", linestyle="--", linewidth=1, label="paper's 5 % bound")
    axis.set_xticks(x + 0.4 - width / 2, adroit.FINGER_JOINTS, rotation=60, fontsize=7)
    axis.set_ylabel("test error, % of joint range")
    axis.legend(fontsize=7, ncol=4)
    axis.set_title("Regressor R(z) per-joint error (Figure 4 analogue)")
    figure.tight_layout()
    _save(figure, path)
    plt.close(figure)


def figure3(path, ground_truth: Dict[str, np.ndarray], reconstructions: Dict[str, dict]):
    """Rows: objects; columns: a test cloud (grey) and its reconstructions (blue) per z."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(ground_truth)
    z_dims = sorted({z for r in reconstructions.values() for z in r})
    columns = 1 + len(z_dims)
    figure = plt.figure(figsize=(2.6 * columns, 2.6 * len(names)))
    for row, name in enumerate(names):
        clouds = [("ground truth", ground_truth[name], "0.5")] + [
            (f"CNF z={z}", reconstructions[name][z], "tab:blue") for z in z_dims
            if z in reconstructions[name]]
        for col, (title, cloud, color) in enumerate(clouds):
            axis = figure.add_subplot(len(names), columns, row * columns + col + 1,
                                      projection="3d")
            axis.scatter(*np.asarray(cloud).T, s=0.5, c=color)
            axis.set_axis_off()
            axis.set_title(f"{name}: {title}" if col == 0 else title, fontsize=8)
    figure.tight_layout()
    _save(figure, path)
    plt.close(figure)
