"""synergy_suite: natural grasping and relocation with an anthropomorphic hand."""

from setuptools import find_packages, setup

setup(
    name="synergy_suite",
    version="0.1.0",
    description=("dm_control tasks, JAX synergy models and an NPG agent for grasping "
                 "and relocating objects with the ADROIT hand"),
    long_description=open("README.md", encoding="utf-8").read(),
    long_description_content_type="text/markdown",
    python_requires=">=3.10",
    packages=find_packages(include=["synergy_suite", "synergy_suite.*"]),
    package_data={"synergy_suite": ["models/pretrained/*/*", "agents/npg/pretrained/*/*"]},
    install_requires=[
        "absl-py>=1.4,<3",
        "coacd>=1.0.5,<2",  # convex decomposition of user meshes
        "diffrax>=0.6,<0.8",  # adaptive ODE solvers with checkpointed backprop (the CNF)
        "dm-control>=1.0.27,<1.1",
        "dm-env>=1.6,<2",
        "flax>=0.8,<0.13",
        # Source of the ADROIT model files (read from the installed wheel).
        "gymnasium-robotics>=1.2,<1.5",
        "imageio>=2.30,<3",
        "imageio-ffmpeg>=0.4.9,<1",  # mp4 writing; ships its own ffmpeg
        "jax>=0.4.30,<0.13",
        "mujoco>=3.2.7,<5",
        "numpy>=1.24,<3",
        "optax>=0.2.5,<0.3",  # optax.tree.norm
        "matplotlib>=3.7,<4",  # learning curves
        "scipy>=1.10,<2",  # trimesh's convex hulls, GAE's linear filter
        # Farama's maintained dm_env -> Gymnasium adapter (tasks/gymnasium_view.py).
        "shimmy>=2.0,<3",
        "tensorboardX>=2.6,<3",  # TensorBoard event files without TensorFlow
        "tqdm>=4.60,<5",
        "trimesh>=4.0,<6",
    ],
    extras_require={
        "test": ["pytest>=7.4,<10", "pytest-xdist>=3.3,<4", "ray>=2.9,<3"],
        "ray": ["ray>=2.9,<3"],
    },
)
