"""The live suite's viewer topics (:mod:`exo_pipeline.tf_outputs` offline): ``/robot_description``
latched (transient-local, reliable, depth 1), ``/tf`` of every URDF joint and the two
centre-of-pressure frames per estimate, and each foot's load about its centre of pressure
(``/exo/ground_reaction/<foot>/cop``; the world-origin ``/exo/ground_reaction/<foot>`` too
when the node has no estimated-GRF publisher of it) with its arrow markers
(``/exo/ground_reaction/markers``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from geometry_msgs.msg import Point, TransformStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from exo_dynamics.model import FEET, Biped
from exo_pipeline import tf_outputs as tfo
from exo_sensors.joint_filter import Estimate

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RosTools:
    """Publishers of the viewer topics on ``node``; :meth:`publish` once per frame."""

    def __init__(self, node: Node, biped: Biped, qos: Any, world_wrenches: bool) -> None:
        """``world_wrenches``: also publish the contract's world-origin foot loads."""
        self.biped = biped
        self.chain = tfo.urdf_chain(biped)
        self.sole = {f: biped.frame[f"sole_{f[-1]}"] for f in FEET}
        self.pub_description = node.create_publisher(String, tfo.ROBOT_DESCRIPTION, LATCHED)
        self.pub_description.publish(String(data=biped.urdf))
        self.pub_tf = node.create_publisher(TFMessage, tfo.TF, qos)
        self.pub_cop = {f: node.create_publisher(WrenchStamped, tfo.COP_TOPIC.format(foot=f), qos)
                        for f in FEET}
        self.pub_world = ({f: node.create_publisher(WrenchStamped, tfo.GRF_TOPIC.format(foot=f),
                                                    qos) for f in FEET}
                          if world_wrenches else {})
        self.pub_markers = node.create_publisher(MarkerArray, tfo.MARKERS, qos)
        self.frames = [(p, c) for p, c in self.chain.pairs] + [
            (tfo.WORLD, tfo.COP_FRAME[f]) for f in FEET]

    def publish(self, est: Estimate, loads: Mapping[str, Any], stamp: Any) -> None:
        """The transforms at ``est`` and the loads (foot -> object with ``.wrench``)."""
        xyz, quat = tfo.link_transforms(self.biped, self.chain, self.biped.to_pin(est.q))
        wrench = {f: np.asarray(loads[f].wrench, float)[None, :6] if f in loads
                  else np.zeros((1, 6)) for f in FEET}
        cops = {f: tfo.centre_of_pressure(
            wrench[f], self.biped.data.oMf[self.sole[f]].translation[None, :]) for f in FEET}
        msg = TFMessage()
        for k, (parent, child) in enumerate(self.frames):
            tr = TransformStamped()
            tr.header.stamp, tr.header.frame_id, tr.child_frame_id = stamp, parent, child
            t, r = tr.transform.translation, tr.transform.rotation
            if k < len(self.chain.pairs):
                t.x, t.y, t.z = (float(v) for v in xyz[k])
                r.x, r.y, r.z, r.w = (float(v) for v in quat[k])
            else:
                t.x, t.y, t.z = (float(v) for v in cops[FEET[k - len(self.chain.pairs)]][0][0])
            msg.transforms.append(tr)
        self.pub_tf.publish(msg)
        for f in FEET:
            force = wrench[f][0, :3]
            for pubs, frame, moment in ((self.pub_cop, tfo.COP_FRAME[f], cops[f][1][0]),
                                        (self.pub_world, tfo.WORLD, wrench[f][0, 3:])):
                if f not in pubs:
                    continue
                w = WrenchStamped()
                w.header.stamp, w.header.frame_id = stamp, frame
                w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = (float(v) for v in force)
                w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = (
                    float(v) for v in moment)
                pubs[f].publish(w)
        self.pub_markers.publish(self._markers(wrench, cops, stamp))

    @staticmethod
    def _markers(wrench: Mapping[str, np.ndarray], cops: Mapping[str, Any], stamp: Any
                 ) -> MarkerArray:
        out = MarkerArray()
        for i, f in enumerate(FEET):
            start, end = tfo.arrow_points(cops[f][0], wrench[f][:, :3])
            m = Marker(ns="ground_reaction", id=i, type=Marker.ARROW, action=Marker.ADD)
            m.header.stamp, m.header.frame_id = stamp, tfo.WORLD
            m.pose.orientation.w = 1.0
            m.scale.x, m.scale.y, m.scale.z = 0.02, 0.04, 0.06
            m.color.r, m.color.g, m.color.b = tfo.ARROW_RGB[f]
            m.color.a = 0.9 if wrench[f][0, 2] > 0.0 else 0.0
            m.points = [Point(x=float(p[0, 0]), y=float(p[0, 1]), z=float(p[0, 2]))
                        for p in (start, end)]
            out.markers.append(m)
        return out
