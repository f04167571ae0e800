"""Former home of the record reader of ``optdesign collide``; now :mod:`optdesign.results_format`.

Kept as a re-export so that imports written before the move keep working; new code
imports from :mod:`optdesign.results_format`.
"""

from optdesign.results_format import NON_RECORD_STEMS as SKIPPED_STEMS
from optdesign.results_format import DesignRecord, RecordError, find_records
from optdesign.results_format import read_design_record as read_record

__all__ = ["SKIPPED_STEMS", "DesignRecord", "RecordError", "find_records", "read_record"]
