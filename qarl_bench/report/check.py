"""The report settings that only the registry and the runs can check: the metric, the reference and
the formats that ``qarl-bench report --metric/--reference/--formats`` names. (The suite's own
``report:`` block is checked at ``validate``, located, by ``suite.resolve.check_report``.)"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from qarl_bench.errors import did_you_mean


def report_problems(settings: dict[str, Any], registry: Any, algorithms: Iterable[str] | None,
                    given: Iterable[str] | None = None) -> list[tuple[str, str]]:
    """(key, message) for every named thing in ``settings`` that does not exist.

    ``algorithms``: the labels the reference may name (None: not checked). ``given``: the keys the
    user wrote (default: every key of settings); a default the user did not write is not an error
    (a suite without SAC keeps reference 'sac' and reports no comparison).
    """
    given = set(settings if given is None else given)
    out = []
    metrics = registry.names("metric")
    metric = settings.get("metric")
    if "metric" in given and metric is not None and metric not in metrics:
        out.append(("metric", f"report metric {metric!r} is not a registered metric"
                              f"{did_you_mean(str(metric), metrics)} (known: {', '.join(metrics)})"))
    reference = settings.get("reference")
    labels = sorted(set(algorithms)) if algorithms is not None else None
    if "reference" in given and labels is not None and reference not in labels:
        out.append(("reference", f"report reference {reference!r} is not an algorithm of this "
                                 f"suite{did_you_mean(str(reference), labels)} (its labels: "
                                 f"{', '.join(labels)})"))
    reporters = registry.names("reporter")
    for name in settings.get("formats") or () if "formats" in given else ():
        if name not in reporters:
            out.append(("formats", f"report format {name!r} is not a registered reporter"
                                   f"{did_you_mean(str(name), reporters)} (known: "
                                   f"{', '.join(reporters)})"))
        elif registry.get("reporter", name).write is None:
            out.append(("formats", f"reporter {name!r} follows runs live: use `qarl-bench run "
                                   f"--live {name}`, not report formats"))
    return out
