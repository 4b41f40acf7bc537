"""The controller: the report's Sense-Think-Act algorithm (SPEC §4–§6) as pure Python.

``core.Controller`` is fed one body frame per control tick and answers wheel speeds; the policies
(``policy``), the exploration tree (``tree``), the motion primitives (``motion``) and the
enumerations (``enums``) know nothing of Zenoh, so they are tested in process; ``actor`` wraps
them in an actor.
"""
