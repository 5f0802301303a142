"""
What an identified model looks like to the outside.

The calibration file schema (plain dictionaries), the URDF text and the link sketch both draw.
"""

from screw_calib.core.description.schema import model_from_dict, model_to_dict
from screw_calib.core.description.sketch import (
    common_normal_feet, link_sketch, project_point_onto_line)
from screw_calib.core.description.urdf import urdf_from_model

__all__ = [
    'common_normal_feet',
    'link_sketch',
    'model_from_dict',
    'model_to_dict',
    'project_point_onto_line',
    'urdf_from_model',
]
