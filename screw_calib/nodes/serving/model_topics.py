"""The latched topics of a served model: screw axes, URDF, calibration YAML, screws, accuracy."""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np

from screw_calib.core.description import urdf_from_model
from screw_calib.core.kinematics import ArmModel
from screw_calib.io import accuracy_to_message, dumps_calibration, model_markers
from screw_calib.nodes.ros import latched_qos
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from visualization_msgs.msg import MarkerArray


def labelled_array(values: np.ndarray, labels: tuple[str, str]) -> Float64MultiArray:
    """
    Build a row-major 2-D ``Float64MultiArray`` whose two dimensions carry the given labels.

    Parameters
    ----------
    values : numpy.ndarray, shape (rows, columns)
        The matrix.
    labels : tuple of str
        Labels of the row and column dimensions (e.g. ``'twist:wx,wy,wz,vx,vy,vz'``).

    """
    rows, columns = values.shape
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=labels[0], size=rows, stride=rows * columns),
                      MultiArrayDimension(label=labels[1], size=columns, stride=columns)]
    msg.layout.data_offset = 0
    msg.data = np.ascontiguousarray(values, dtype=np.float64).reshape(-1).tolist()
    return msg


class ModelTopics:
    """
    Latched (transient local) publishers of a model, republished whenever the model changes.

    ``~/screw_axes`` (MarkerArray, an arrow per joint), ``~/robot_description`` (URDF),
    ``~/calibration`` (the calibration YAML), ``~/screws`` (n x 6 rows ``[w; v]``) and, when
    the model carries an ``accuracy`` section, ``~/accuracy`` (``diagnostic_msgs/
    DiagnosticArray``: the health-figure message ROS tools show; level WARN when the
    verification failed).

    """

    def __init__(self, node: Any) -> None:
        """Create the publishers on ``node``."""
        latched = latched_qos()
        self.screw_axes_pub = node.create_publisher(MarkerArray, '~/screw_axes', latched)
        self.description_pub = node.create_publisher(String, '~/robot_description', latched)
        self.calibration_pub = node.create_publisher(String, '~/calibration', latched)
        self.screws_pub = node.create_publisher(Float64MultiArray, '~/screws', latched)
        self.accuracy_pub = node.create_publisher(DiagnosticArray, '~/accuracy', latched)
        self.node = node

    def publish(self, model: ArmModel) -> None:
        """Publish ``model`` on every topic."""
        self.screw_axes_pub.publish(model_markers(model))
        self.description_pub.publish(String(data=urdf_from_model(model)))
        self.calibration_pub.publish(String(data=dumps_calibration(model)))
        self.screws_pub.publish(labelled_array(
            model.screws, ('joint:' + ','.join(model.names), 'screw:wx,wy,wz,vx,vy,vz')))
        accuracy = (model.metadata or {}).get('accuracy')
        if accuracy:
            self.accuracy_pub.publish(accuracy_to_message(
                accuracy, self.node.get_fully_qualified_name(),
                self.node.get_clock().now().nanoseconds))
