"""``hybrid view``: a local web page for a class, on the top of the library (docs/view.md).

:mod:`~hybrid.view.data` answers the page's questions with the library's own parts (the task and
its encodings, the planner's distances and exact values, a run's agent, the comparator, the
policy check) as plain JSON-ready dicts; :mod:`~hybrid.view.server` serves them and the one
static page in ``static/`` over the standard library's HTTP server on 127.0.0.1;
:mod:`~hybrid.view.markdown` turns a study report's markdown into the page's HTML.
"""
