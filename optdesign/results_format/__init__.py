"""The format of a results folder: ``<robot>.json`` records and the summary, read and written.

One source for what ``optdesign run`` writes and what ``check``, ``collide``,
``clearance`` and ``sensitivity`` read back:

* :mod:`.files` — the files of a folder (:data:`NON_RECORD_STEMS`, :func:`record_path`,
  :func:`record_candidates`, :func:`record_robot`, :func:`record_patient`), the JSON writer
  (:func:`write_json`) and the JSON values of records (:func:`json_float`,
  :func:`json_list`, :func:`json_matrix`);
* :mod:`.study_record` — a study's ``<robot>.json``, checked key by key
  (:func:`read_study_record`);
* :mod:`.design_record` — the lenient reading ``optdesign collide`` does of any record
  (:func:`read_design_record`, :func:`find_records`);
* :mod:`.summary` — ``summary.json``, ``summary.csv`` and ``timings.json``;
* :mod:`.output` — the output folders every command writes: which it may replace, one
  writer at a time (:func:`~.output.claim_output`), and names that stay in their folder.

Malformed input raises :class:`RecordError`, naming the file and the key. This package
sits low in the layers: it imports only the standard library, NumPy and
:mod:`optdesign.errors`, so that the study, the collision check and the clearance report
can all read records.
"""

from optdesign.results_format.design_record import (
    DesignRecord,
    find_records,
    read_design_record,
)
from optdesign.results_format.files import (
    NON_RECORD_STEMS,
    PATIENT_FOLDER,
    ROBOTS_FOLDER,
    RecordError,
    json_float,
    json_list,
    json_matrix,
    json_text,
    read_json,
    record_candidates,
    record_path,
    record_patient,
    record_robot,
    write_json,
)
from optdesign.results_format.study_record import read_study_record, validate_study_record
from optdesign.results_format.summary import (
    SUMMARY_FIELDS,
    read_summary,
    summary_rows,
    write_summary_files,
)

__all__ = [
    "NON_RECORD_STEMS", "PATIENT_FOLDER", "ROBOTS_FOLDER", "SUMMARY_FIELDS", "DesignRecord",
    "RecordError", "find_records", "json_float", "json_list", "json_matrix", "json_text",
    "read_design_record", "read_json", "read_study_record", "read_summary",
    "record_candidates", "record_path", "record_patient", "record_robot", "summary_rows",
    "validate_study_record", "write_json", "write_summary_files",
]
