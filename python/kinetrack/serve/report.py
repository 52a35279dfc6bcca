"""A patient's period report as one self-contained HTML page: the daily summaries and the
alerts of the period. Every value reaching the page is escaped (Jinja2 autoescape)."""

from __future__ import annotations

from jinja2 import Environment

_ENV = Environment(autoescape=True)
_TEMPLATE = _ENV.from_string(
    """<!doctype html><html lang="en"><head><meta charset="utf-8">
<title>kinetrack report: {{ p.name }}</title>
<style>body{font:14px system-ui,sans-serif;margin:2em}table{border-collapse:collapse}
td,th{border:1px solid #999;padding:2px 6px;text-align:right}th{background:#eee}</style></head><body>
<h1>Report: {{ p.name }} <small>({{ p.id }})</small></h1>
<p>Time zone {{ p.tz }} · placement {{ p.placement }} · period {{ day_from or "start" }} – {{ day_to or "today" }}</p>
<h2>Daily summaries</h2>
{% if days %}<table><tr><th>day</th>{% for c in cols %}<th>{{ c }}</th>{% endfor %}</tr>
{% for d in days %}<tr><td>{{ d.day }}</td>{% for c in cols %}<td>{{ fmt(d.data.get(c)) }}</td>{% endfor %}</tr>{% endfor %}
</table>{% else %}<p>No complete day yet.</p>{% endif %}
<h2>Alerts</h2>
{% if alerts %}<table><tr><th>event time (UTC)</th><th>rule</th><th>severity</th><th>message</th><th>state</th><th>late</th></tr>
{% for a in alerts %}<tr><td>{{ a.event_time }}</td><td>{{ a.rule }}</td><td>{{ a.severity }}</td><td>{{ a.message }}</td>
<td>{{ a.state }}</td><td>{{ "yes" if a.late else "" }}</td></tr>{% endfor %}</table>{% else %}<p>No alerts.</p>{% endif %}
</body></html>"""
)
COLUMNS = (
    "wear_h",
    "steps",
    "walking_min",
    "lying_h",
    "sitting_h",
    "standing_h",
    "sit_to_stand",
    "ws_all_avg",
    "enmo_mean_mg",
)


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def render_report(patient: dict, days: list[dict], alerts: list[dict], day_from: str | None, day_to: str | None) -> str:
    return _TEMPLATE.render(
        p=patient, days=days, alerts=alerts, cols=COLUMNS, fmt=_fmt, day_from=day_from, day_to=day_to
    )
