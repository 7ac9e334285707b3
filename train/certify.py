"""``redgraf certify``: the certified bound on what any Byzantine behaviour can do (``redgraf_env.certify``), per
filter, beside the theory's R* and cap C, with the boxes that hold every regular state."""

from __future__ import annotations

from dataclasses import dataclass

from redgraf_env.certify import Certificate, certify, guarantee
from redgraf_env.scenario import Scenario
from redgraf_env.theory import analyse
from redgraf_env.train.specs import InstanceRef

DEFAULT_ALGORITHMS = ("cwtm", "sdmmfd", "sdfd", "rvo")


@dataclass(frozen=True)
class CertifyResult:
    """``redgraf certify``'s results: ``payload`` (its JSON), the ``scenario`` and the ``certificates`` of the
    filters that have one (their boxes, for the figure)."""

    payload: dict
    scenario: Scenario
    certificates: dict[str, Certificate]


def certify_filters(where: InstanceRef, algorithms: list[str] | None = None, weights: str = "random") -> CertifyResult:
    """The certificate of every filter of ``algorithms`` on ``where`` (those without a guarantee are listed as not
    certified), beside the theory's a-priori R* and C."""
    results, boxes = {}, {}
    for name in algorithms or DEFAULT_ALGORITHMS:
        sc = where.resolve(name)
        theory = analyse(sc, name)
        entry = {"R_star_bound": theory.R_star_bound, "cap_bound": theory.cap_bound}
        if guarantee(name) is None:
            results[name] = {**entry, "certified": None, "reason": "no guarantee confines the filter's output"}
            continue
        cert = certify(sc, name, weights=weights)
        boxes[name] = cert
        results[name] = {**cert.summary(), **entry}
    payload = {"scenario": where.scenario, "seed": where.seed, "weights": weights, "certificates": results}
    return CertifyResult(payload, sc, boxes)
