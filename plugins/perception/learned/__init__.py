"""The learned rope perception (issue 15): a cable-mask segmenter and an end-point detector in plain torch.

Trained from scratch on simulator renders that label themselves (:mod:`.dataset`), with the
recipe that reproduces them (:mod:`.training`). This module imports nothing heavy.
"""
