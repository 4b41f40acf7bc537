"""Openings confirmed over frames: lost echoes held as the last wall, a real opening believed."""

from __future__ import annotations

from actors.controller.echoes import CONFIRM_FRAMES, SIDE_OPEN_M, EchoFilter
from bridge.messages import Frame


def frame(seq: int, left: float | None) -> Frame:
    return Frame(seq=seq, t_s=0.05 * seq, front_m=0.3, left_m=left, right_m=0.2, yaw_deg=0.0, gate=False)


def test_four_lost_echoes_in_a_row_are_held_as_the_wall() -> None:
    echoes = EchoFilter()
    assert echoes.confirm(frame(0, 0.19)).left_m == 0.19
    # four firings lost in a row, 60 ms apart, read as nothing over five 50 ms frames
    assert [echoes.confirm(frame(1 + k, None)).left_m for k in range(5)] == [0.19] * 5
    assert echoes.confirm(frame(6, 0.2)).left_m == 0.2


def test_an_opening_is_believed_once_read_for_the_confirming_frames() -> None:
    echoes = EchoFilter()
    echoes.confirm(frame(0, 0.19))
    seen = [echoes.confirm(frame(1 + k, None)).left_m for k in range(CONFIRM_FRAMES)]
    assert seen == [0.19] * (CONFIRM_FRAMES - 1) + [None]
    assert echoes.confirm(frame(9, SIDE_OPEN_M + 0.05)).left_m is None  # a far corner is open too


def test_exact_rays_are_believed_at_once() -> None:
    echoes = EchoFilter(frames=1)
    echoes.confirm(frame(0, 0.19))
    assert echoes.confirm(frame(1, None)).left_m is None
