"""The foothold queue's editing and sending, on a real viser server (no browser needed)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import viser

from groundstation._planner import FootholdPlanner
from robot_link import Foothold, ModeRequest
from tests.helpers import CAMERA, STEP, LocalLease, ray_to


class FakeLink:
    state = None

    def __init__(self) -> None:
        self.plans: list[tuple[Foothold, ...]] = []
        self.tokens: list[int] = []

    def fresh_truth(self):
        return SimpleNamespace(foot_x=0.0, foot_z=0.0)

    def send_footholds(self, footholds, *, lease=0, sender=""):
        self.plans.append(tuple(footholds))
        self.tokens.append(lease)
        return SimpleNamespace(seq=len(self.plans))


@pytest.fixture
def planner(request):
    # A test picks the terrain with @pytest.mark.parametrize("planner", [...], indirect=True);
    # the step by default. ``clock`` is the time of the terrain as the station draws it.
    terrain = getattr(request, "param", STEP)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    link, lease, notes, modes = FakeLink(), LocalLease(), [], []
    clock = SimpleNamespace(t=0.0)
    lease.acquire_if_free(1)
    p = FootholdPlanner(
        server,
        link,
        lease,
        send_mode=lambda cid, r: modes.append((cid, r)),
        notify=lambda cid, title, body: notes.append((cid, title, body)),
        terrain_time=lambda: clock.t,
    )
    p.set_info({"planar": True, "terrain": terrain, "vz_nominal": 3.0})
    panel = p.build_panel(server.gui, 1)
    try:
        yield SimpleNamespace(
            p=p, link=link, lease=lease, notes=notes, modes=modes, panel=panel, clock=clock
        )
    finally:
        server.stop()


def click(p, client_id, point):
    origin, direction = ray_to(point, CAMERA)
    p._on_click(SimpleNamespace(client_id=client_id, ray_origin=origin, ray_direction=direction))


def test_click_edit_undo_and_send(planner):
    p, link = planner.p, planner.link
    click(p, 1, (0.35, 0.0, 0.0))
    click(p, 1, (0.95, 0.0, 0.43))
    assert [(round(f.x, 2), round(f.z, 2)) for f in p.queue] == [(0.35, 0.0), (0.95, 0.43)]
    assert p.queue[1].vz == pytest.approx(3.22)  # enough to clear the step with margin
    assert "UNSENT CHANGES" in planner.panel.marker.content
    assert "(2) x 0.95 z 0.43" in planner.panel.list_text.content
    p.set_vz(1, 1, 3.6)
    assert p.queue[1].vz == 3.6
    p.delete(1, 0)
    assert len(p.queue) == 1
    p.undo(1)
    p.undo(1)
    assert len(p.queue) == 2 and p.queue[1].vz == pytest.approx(3.22)
    p.send(1)
    assert len(link.plans) == 1 and link.plans[0][1].z == pytest.approx(0.43)
    assert "sent (plan 1)" in planner.panel.marker.content
    p.clear(1)
    assert p.queue == [] and "UNSENT CHANGES" in planner.panel.marker.content
    p.mode(1, ModeRequest.FOOTHOLDS)
    assert planner.modes == [(1, ModeRequest.FOOTHOLDS)]


def test_unreachable_footholds_are_marked_and_not_sent(planner):
    p, link = planner.p, planner.link
    click(p, 1, (2.5, 0.0, 0.43))  # 2.5 m in one hop: |vx| > 1.5 m/s
    assert not p.plans[0].reachable
    assert "UNREACHABLE" in planner.panel.list_text.content
    p.send(1)
    assert link.plans == [] and planner.notes[-1][1] == "Not sent"


def test_a_watcher_cannot_edit(planner):
    p = planner.p
    click(p, 2, (0.35, 0.0, 0.0))  # no panel for 2, and not the pilot
    p.build_panel(p._server.gui, 2)
    click(p, 2, (0.35, 0.0, 0.0))
    p.clear(2)
    p.send(2)
    assert p.queue == [] and planner.link.plans == []
    assert planner.notes and all(n[0] == 2 and n[1] == "View only" for n in planner.notes)


def test_the_first_foothold_becomes_a_leap_once_the_robot_stands(planner):
    from robot_link import Mode, Phase

    p, link = planner.p, planner.link
    click(p, 1, (0.35, 0.0, 0.0))
    assert not p.leap_first and "leap" not in planner.panel.list_text.content
    hop_scatter = p.plans[0].scatter
    link.state = SimpleNamespace(phase=Phase.STANCE, mode=Mode.STAND, x=0.0)
    p.refresh()
    assert p.leap_first and "(1) leap," in planner.panel.list_text.content
    assert p.plans[0].scatter < hop_scatter


def _moving_platform():
    from sim2d import terrain_geometry

    return terrain_geometry("moving-platform")


@pytest.mark.parametrize("planner", [_moving_platform()], indirect=True)
def test_a_click_on_the_moving_board_uses_its_drawn_pose(planner):
    p = planner.p
    planner.clock.t = 1.0  # drawn a quarter period on: 0.55..0.95 m, top 0.15 m
    click(p, 1, (0.88, 0.0, 0.15))
    assert [(round(f.x, 2), round(f.z, 2)) for f in p.queue] == [(0.88, 0.15)]
    assert p.queue[0].extent == pytest.approx((0.55, 0.95))
    assert "(1) x 0.88 z 0.15" in planner.panel.list_text.content
    # Where the board was at t = 0 there is nothing now (the ray passes over the floor
    # strip): nothing is added, and the pilot is told.
    click(p, 1, (0.45, 0.0, 0.10))
    assert len(p.queue) == 1 and planner.notes[-1][1:] == (
        "No surface there",
        "Click on a terrain top: the ground, a box, the foam or a board.",
    )
    click(p, 1, (0.45, 0.0, 0.0))  # the floor there
    assert (round(p.queue[1].x, 2), p.queue[1].z) == (0.45, 0.0)
