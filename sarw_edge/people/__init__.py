"""People in camera images: BlazePose on LiteRT (:mod:`~sarw_edge.people.blazepose`),
its SSD and region arithmetic (:mod:`~sarw_edge.people.ssd`, :mod:`~sarw_edge.people.roi`)
and a multi-person tracker with stable ids (:mod:`~sarw_edge.people.tracker`).

Pure but for the model runtime: frames in, keypoints out; no bus, no clock
(time comes in as image stamps)."""
