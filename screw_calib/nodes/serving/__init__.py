"""
The identifier node's parts, by concern (``screw_calib.nodes.identifier`` is the node).

``parameters`` (its ROS parameters), ``model_topics`` (the latched topics of the served model),
``pose_stream`` (the pose thread: JointState in, tip pose out) and ``live_identification``
(arc groups in, screws out).
"""

from screw_calib.nodes.serving.live_identification import LiveIdentification
from screw_calib.nodes.serving.model_topics import labelled_array, ModelTopics
from screw_calib.nodes.serving.parameters import live_config, PARAMETERS
from screw_calib.nodes.serving.pose_stream import PoseStream

__all__ = ['labelled_array', 'live_config', 'LiveIdentification', 'ModelTopics', 'PARAMETERS',
           'PoseStream']
