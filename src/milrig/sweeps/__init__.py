"""``milrig sweep`` and the one engine of many runs: the spec and its plan (:mod:`.sweep`), the
pools and the batch driver every command that takes ``--workers`` runs on (:mod:`.batch`), the
results on disk (:mod:`.results`) and the sweep's figure (:mod:`.figures`)."""
