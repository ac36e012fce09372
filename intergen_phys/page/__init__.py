"""The report page (``report.html``): one self-contained HTML file per audit or quick look.

:mod:`.payload` packs what the page shows of one audited clip, :mod:`.html` assembles the page.
"""

#: The folder beside a report that holds one page payload per clip (``NAME.json``).
VIEW_FOLDER = "view"
