"""Evidence pictures of generated grasps: renders of kept grasps and a contact map."""

import numpy as np

from synergy_suite.data import grasps, set_back, synthesis


def render_grasps(object_name: str, seeds, band, size: int = 240):
    """Offscreen renders of the closed hand (before the lift) for each grasp seed,
    attempted set back within `band` (as their dataset's were)."""
    from dm_control.mujoco import engine
    env, mesh = synthesis.attempt_environment(object_name)
    sampler = set_back.sampler(band)
    images = []

    def shoot(physics):
        camera = engine.MovableCamera(physics, height=size, width=size)
        position = env.task.prop.get_pose(physics)[0]
        camera.set_pose(lookat=position, distance=0.45, azimuth=150, elevation=-25)
        images.append(camera.render())

    for seed in seeds:
        grasps.attempt(env, int(seed), sampler, mesh=mesh, observer=shoot)
    return images


def grasp_sheet(path, object_names, images_per_object, clouds, title_note=""):
    """One PNG: per object a row of grasp renders and a contact point cloud."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    columns = max(len(v) for v in images_per_object.values()) + 1
    figure = plt.figure(figsize=(2.4 * columns, 2.4 * len(object_names)))
    for row, name in enumerate(object_names):
        for col, image in enumerate(images_per_object[name]):
            axis = figure.add_subplot(len(object_names), columns, row * columns + col + 1)
            axis.imshow(image)
            axis.set_axis_off()
            if col == 0:
                axis.set_title(name, loc="left", fontsize=9)
        vertices, values = clouds[name]
        axis = figure.add_subplot(len(object_names), columns, row * columns + columns,
                                  projection="3d")
        order = np.argsort(values)
        axis.scatter(*vertices[order].T, c=values[order], cmap="inferno", s=1, vmin=0, vmax=1)
        axis.set_axis_off()
        axis.set_box_aspect(np.ptp(vertices, axis=0))
        axis.set_title("contact map", fontsize=8)
    figure.suptitle(f"Kept grasps (closed hand before lift) and one contact map{title_note}",
                    fontsize=10)
    figure.tight_layout()
    from synergy_suite import fileio
    with fileio.atomic_output(path) as tmp:
        figure.savefig(tmp, format="png", dpi=80)
    plt.close(figure)
