"""Files: the measured-log CSV format and a run's result files.

The log format of any robot (:mod:`.log_format`) is read by :func:`.log_reading.read_log`
in steps, one module each: the input file (:mod:`.log_file`), its header
(:mod:`.log_header`), its cells (:mod:`.log_table`), the rows cleaned (:mod:`.log_cleaning`),
uniform segments (:mod:`.log_segments`), joint rates (:mod:`.log_rates`), units and scale
(:mod:`.log_units`); :mod:`.log_writing` writes logs. :mod:`.results` and :mod:`.jsonio`
write a run's results.
"""
