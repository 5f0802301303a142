"""The identification engine of one live window, and the merge of its joint into the model."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import ArmModel, Joint
from screw_calib.core.live.imu_terms import live_imu_section
from screw_calib.core.recording import Recording

#: Identifies one joint from a single-joint window: ``engine(recording, joint_name) -> Joint``.
WindowEngine = Callable[[Recording, str], Joint]


def engine_from_identify(config_factory: Callable[[str], object] | None = None,
                         gravity: str = 'auto',
                         imu_calibration: object | None = None) -> WindowEngine:
    """
    Window engine built on ``screw_calib.core.identification.identify_recording``.

    Parameters
    ----------
    config_factory : callable, optional
        ``config_factory(joint_name) -> IdentificationConfig`` for one window; by default
        ``IdentificationConfig(joint_order=(joint_name,), gravity=gravity)``.
    gravity : str
        Gravity model of the default configuration: ``'auto'``, ``'on'`` or ``'off'``.
    imu_calibration : ImuCalibration, optional
        An earlier IMU calibration the default configuration applies to every window.

    """
    def factory(name: str) -> object:
        return IdentificationConfig(joint_order=(name,), gravity=gravity,
                                    imu_calibration=imu_calibration)

    make_config = config_factory or factory

    def engine(recording: Recording, joint_name: str) -> Joint:
        result = identify_recording(recording, make_config(joint_name))
        return result.model.joint(joint_name)

    return engine


def merge_joint(model: ArmModel | None, joint: Joint, chain: tuple[str, ...],
                known: dict[str, Joint], reference_frame: str = 'imu_home',
                imu_frame: str = 'imu_link') -> ArmModel | None:
    """
    Replace (or add) one joint; return the full model once every joint of ``chain`` is known.

    Parameters
    ----------
    model : ArmModel or None
        Current model (its joints seed ``known``); None when live identification starts empty.
    joint : Joint
        Newly identified joint.
    chain : tuple of str
        Chain order, base first.
    known : dict of str to Joint
        Joints identified so far (updated in place).
    reference_frame, imu_frame : str
        Frames for a model built from scratch (a given model keeps its own).

    Returns
    -------
    ArmModel or None
        The updated model, or None while some joint of the chain is still unknown.

    """
    if model is not None:
        for existing in model.joints:
            known.setdefault(existing.name, existing)
        reference_frame, imu_frame = model.reference_frame, model.imu_frame
    previous = known.get(joint.name)
    if previous is not None:
        # The recording knows nothing of limits: keep the ones the model had.
        joint = replace(joint, lower=previous.lower, upper=previous.upper)
    known[joint.name] = joint
    if not all(name in known for name in chain):
        return None
    # The served model's IMU terms (applied to the windows) stay; from scratch none were.
    return ArmModel(joints=tuple(known[name] for name in chain), reference_frame=reference_frame,
                    imu_frame=imu_frame,
                    metadata=dict(model.metadata) if model is not None
                    else {'imu': live_imu_section()})
