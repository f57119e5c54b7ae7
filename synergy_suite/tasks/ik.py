"""Inverse kinematics of a site: dm_control's qpos_from_site_pose, in MuJoCo's arithmetic.

Why not dm_control's own: it solves with np.linalg (LAPACK and BLAS), whose last
bits vary with the CPU's kernel, so every scripted plan, and every episode that
follows one, would differ between machines (synergy_suite.portable). This is the
same damped least-squares iteration, with the same defaults; the undamped step is
what dm_control's lstsq on J^T J gives where J has full rank: (J^T J)^-1 J^T e with
more constraints than joints, else the minimum-norm J^T (J J^T)^-1 e.
"""

import copy
import dataclasses
from typing import Optional, Sequence

import mujoco
import numpy as np

from synergy_suite import portable


@dataclasses.dataclass(frozen=True)
class IKResult:
    qpos: np.ndarray
    err_norm: float
    steps: int
    success: bool


def _solve_spd(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """matrix^-1 vector for a symmetric positive (semi-)definite matrix, by Cholesky."""
    factor = np.ascontiguousarray(matrix)
    mujoco.mju_cholFactor(factor, 1e-12)
    out = np.empty(len(vector))
    mujoco.mju_cholSolve(out, factor, np.ascontiguousarray(vector))
    return out


def _joint_step(jac: np.ndarray, err: np.ndarray, regularization: float) -> np.ndarray:
    """The joint update that moves the site by `err` (rows of `jac`: err's axes):
    damped least squares, or where undamped the pseudo-inverse step (as lstsq)."""
    rows, cols = jac.shape
    if regularization > 0 or rows > cols:  # (J^T J + l I) dq = J^T e
        hessian = np.empty((cols, cols))
        mujoco.mju_mulMatTMat(hessian, jac, jac)
        hessian[np.diag_indices(cols)] += regularization
        gradient = np.empty(cols)
        mujoco.mju_mulMatTVec(gradient, jac, err)
        return _solve_spd(hessian, gradient)
    gram = np.empty((rows, rows))  # the minimum-norm step J^T (J J^T)^-1 e
    mujoco.mju_mulMatMatT(gram, jac, jac)
    step = np.empty(cols)
    mujoco.mju_mulMatTVec(step, jac, _solve_spd(gram, err))
    return step


def joint_dofs(physics, joint_names: Optional[Sequence[str]]) -> np.ndarray:
    """The dof indices of `joint_names` (None: every dof), in their order."""
    if joint_names is None:
        return np.arange(physics.model.nv)
    return np.asarray(physics.named.model.dof_jntid.axes.row.convert_key_item(
        list(joint_names)), np.int64).ravel()


def qpos_from_site_pose(physics, site_name: str, target_pos=None, target_quat=None,
                        joint_names: Optional[Sequence[str]] = None, tol: float = 1e-14,
                        rot_weight: float = 1.0, regularization_threshold: float = 0.1,
                        regularization_strength: float = 3e-2, max_update_norm: float = 2.0,
                        progress_thresh: float = 20.0, max_steps: int = 100,
                        inplace: bool = False) -> IKResult:
    """dm_control.utils.inverse_kinematics.qpos_from_site_pose's arguments and result."""
    if target_pos is None and target_quat is None:
        raise ValueError("IK needs a target position or a target quaternion")
    data = physics.data.ptr if inplace else copy.copy(physics.data.ptr)
    return solve_site(physics.model.ptr, data, physics.model.name2id(site_name, "site"),
                      joint_dofs(physics, joint_names), target_pos, target_quat, tol=tol,
                      rot_weight=rot_weight, regularization_threshold=regularization_threshold,
                      regularization_strength=regularization_strength,
                      max_update_norm=max_update_norm, progress_thresh=progress_thresh,
                      max_steps=max_steps, copy_qpos=not inplace)


def solve_site(model, data, site_id: int, dofs: np.ndarray, target_pos=None, target_quat=None,
               tol: float = 1e-14, rot_weight: float = 1.0,
               regularization_threshold: float = 0.1, regularization_strength: float = 3e-2,
               max_update_norm: float = 2.0, progress_thresh: float = 20.0,
               max_steps: int = 100, copy_qpos: bool = True) -> IKResult:
    """The iteration itself, in place on a raw MjData of `model` (its qpos ends at the
    solution): what qpos_from_site_pose runs, for callers that hold their own scratch
    MjData (copying a dm_control Physics costs milliseconds, mj_copyData microseconds)."""
    if target_pos is None and target_quat is None:
        raise ValueError("IK needs a target position or a target quaternion")
    mujoco.mj_fwdPosition(model, data)
    site_xpos, site_xmat = data.site_xpos[site_id], data.site_xmat[site_id]
    nv = model.nv
    jac_pos, jac_rot = np.zeros((3, nv)), np.zeros((3, nv))
    quat, neg_quat, err_quat = np.empty(4), np.empty(4), np.empty(4)
    err_rot = np.empty(3)
    update = np.zeros(nv)
    err_norm, success, steps = 0.0, False, 0
    for steps in range(max_steps):
        err_norm, parts = 0.0, []
        if target_pos is not None:
            err_pos = np.asarray(target_pos, np.float64) - site_xpos
            err_norm += portable.norm(err_pos)
            parts.append(("pos", err_pos))
        if target_quat is not None:
            mujoco.mju_mat2Quat(quat, site_xmat)
            mujoco.mju_negQuat(neg_quat, quat)
            mujoco.mju_mulQuat(err_quat, np.asarray(target_quat, np.float64), neg_quat)
            mujoco.mju_quat2Vel(err_rot, err_quat, 1)
            err_norm += portable.norm(err_rot) * rot_weight
            parts.append(("rot", err_rot.copy()))
        if err_norm < tol:
            success = True
            break
        mujoco.mj_jacSite(model, data, jac_pos, jac_rot, site_id)
        jac = np.concatenate([jac_pos if name == "pos" else jac_rot for name, _ in parts])
        err = np.concatenate([e for _, e in parts])
        step = _joint_step(np.ascontiguousarray(jac[:, dofs]), err,
                           regularization_strength if err_norm > regularization_threshold
                           else 0.0)
        step_norm = portable.norm(step)
        if err_norm / step_norm > progress_thresh:
            break  # too little progress
        if step_norm > max_update_norm:
            step *= max_update_norm / step_norm
        update[dofs] = step
        mujoco.mj_integratePos(model, data.qpos, update, 1)
        mujoco.mj_fwdPosition(model, data)
    qpos = data.qpos.copy() if copy_qpos else data.qpos
    return IKResult(qpos=qpos, err_norm=err_norm, steps=steps, success=success)
