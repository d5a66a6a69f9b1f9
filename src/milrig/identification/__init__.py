"""``milrig identify`` and ``milrig log info``: the rig identified from a log (:mod:`.identify`),
what is known of it (:mod:`.facts`), every kind tuned from that (:mod:`.kinds`), the plant fit
and the closed-loop prediction (:mod:`.plant_fit`, :mod:`.prediction`), the check on a second
log (:mod:`.validate`), the report and the figures; :mod:`.from_log` runs it all for the
command and the Python API."""
