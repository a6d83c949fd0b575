"""DropLedger: the dropped mass and the error bound the bounded and pruned recognizers report."""

from __future__ import annotations

import math

from parc.recognition.drop_ledger import DropLedger


def test_nothing_dropped_is_exact_and_stays_so_when_unexplained() -> None:
    led = DropLedger()
    led.step(z=0.25, d=0.0, pending=0.0, bound=0.9)
    assert led.info() == {"discarded_mass": 0.0, "discarded_total": 0.0, "error_bound": 0.0}
    led.unexplained(pending=0.0)  # nothing was dropped: an unexplained observation does not void the bound
    assert led.error_bound == 0.0


def test_the_ghost_grows_by_the_symbols_bound_and_the_dropped_mass() -> None:
    led = DropLedger()
    led.step(z=0.5, d=0.1, pending=0.0, bound=0.8)
    g1 = 0.1 / 0.9
    assert math.isclose(led.ghost, g1) and math.isclose(led.error_bound, g1 / (1 + g1))
    led.step(z=0.4, d=0.0, pending=0.02, bound=0.8)  # the closure's dropped chain mass joins the ghost
    assert math.isclose(led.ghost, (g1 + 0.02) * 0.8 / 0.4)
    assert math.isclose(led.info()["discarded_total"], 1 - 0.9 * 0.98)
    assert led.info()["discarded_mass"] == 0.0


def test_unexplained_after_a_drop_voids_the_bound_until_reset() -> None:
    led = DropLedger()
    led.step(z=0.5, d=0.0, pending=0.0, bound=1.0)
    led.unexplained(pending=1e-9)  # the chain mass dropped may have explained it
    assert math.isinf(led.ghost) and led.error_bound == 1.0
    led.reset()
    assert led.info() == {"discarded_mass": 0.0, "discarded_total": 0.0, "error_bound": 0.0}


def test_mass_given_back_is_a_second_ghost() -> None:
    """``added``: the share given back to the kept states after a drop, carried forward like the ghost, added to
    the bound; 0 gives the bound of a plain drop, bit for bit."""
    plain, back = DropLedger(), DropLedger()
    plain.step(z=0.5, d=0.1, pending=0.0, bound=0.8)
    back.step(z=0.5, d=0.1, pending=0.0, bound=0.8, added=0.0)
    assert plain.info() == back.info() and back.excess == 0.0
    led = DropLedger()
    led.step(z=0.5, d=0.1, pending=0.0, bound=0.8, added=0.08)
    kept = 1 - 0.1 + 0.08
    g, e = 0.1 / kept, 0.08 / kept
    assert math.isclose(led.ghost, g) and math.isclose(led.excess, e)
    assert math.isclose(led.error_bound, g / (1 + g) + e)
    led.step(z=0.4, d=0.0, pending=0.0, bound=0.8)
    assert math.isclose(led.excess, e * 0.8 / 0.4)
    assert math.isclose(led.info()["discarded_total"], 0.1)  # the dropped share, given back or not
    led.step(z=0.01, d=0.5, pending=0.0, bound=1.0, added=0.5)
    assert led.error_bound == 1.0  # capped
