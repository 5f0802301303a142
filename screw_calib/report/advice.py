"""What to do about each warning a run can print (the report's figure 6)."""

from __future__ import annotations

import re

#: (pattern found in the warning text, what to do). First match wins.
ADVICE = (
    (r'encoder scale|gyro rate is .* x the encoder rate',
     'Check that the encoder positions are in radians and the gear ratio is applied; if they '
     'are, the gyro scale factor is off: calibrate the IMU or use its datasheet scale.'),
    (r'largest arc sweeps',
     'Record again with larger arcs for this joint (--set sweep_deg=..., at least 10-20 deg '
     'where the limits allow).'),
    (r'only \d+ arcs',
     'Record again with more repeats (--set repeats=6 or more).'),
    (r'small lever arm',
     "Mount the IMU farther from this joint's axis, or accept a weaker point estimate for it."),
    (r'non-rigid IMU mount|unmodelled motion',
     'Tighten the IMU mount (no foam, no cable pull), check for backlash, then record again.'),
    # A gyro misfit is timing more than the mount: in the simulator a 300 ppm IMU clock alone
    # gives a 26 s recording 4.2 x; backlash, a stepped position loop or 13 Hz joint states
    # leave it at 1.0-1.6 x.
    (r'the encoder does not explain',
     'The gyro does not follow the encoder: stamp the IMU and the joint states at sampling on '
     'one clock, check for gear play between encoder and link and for a mount that twists, '
     'then record again.'),
    (r'down-weighted in the point fit',
     'Look at the starts and stops of the arcs in the timeline: a knock, a mount that slips or '
     'gear play there; tighten the mount or lengthen the arc periods (--set periods_s=[...]), '
     'then record again.'),
    (r'vibration',
     'Stiffen the IMU mount or lower the arc speed (--set periods_s=[...]); a steady tone '
     'usually comes from a fan or a motor drive near the sensor.'),
    (r'lag .* search limit',
     'Check the IMU and encoder clocks (one time source, header stamps at sampling); raise the '
     'lag search range only if a large lag is real.'),
    (r'read as receipt times',
     'The IMU driver stamps each message when it arrives, and its queue flushed: stamp every '
     'sample with its sampling time (the sensor clock or its sample counter). The engine has '
     'moved the stamps onto the sample clock, so this result stands.'),
    (r'irregular|resampled',
     'The IMU stream has irregular stamps or dropped samples: check the driver rate and the '
     'transport (QoS depth, USB), then record again if the gaps are long.'),
    (r'gap',
     'Samples were lost while recording: check the transport and CPU load during recording.'),
    (r"gravity='off' but",
     'Use --gravity auto (or on): the accelerometer sees gravity, so it must be modelled.'),
    (r'no rest phase',
     'Let the arm rest at home for a second before and after the arcs (settle time).'),
    (r'no slow pass',
     'The thesis method needs a slow pass to remove gravity; use the screw method instead.'),
)

FALLBACK = 'Look at the timeline and the fit figures around this joint; record again if unsure.'


def advice_for(warning: str) -> str:
    """Return the action that answers a warning (a general hint when none is known)."""
    for pattern, advice in ADVICE:
        if re.search(pattern, warning, flags=re.IGNORECASE):
            return advice
    return FALLBACK
