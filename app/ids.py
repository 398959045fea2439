"""The identifiers that reach file names and CSV cells, and the patterns they follow.

A participant id has no '_' (it separates the parts of a session's file name); the other ids
start with a letter or a digit, so no cell that holds one can be read by a spreadsheet as a
formula (a leading '=', '+', '-', '@', tab or carriage return).
"""

#: Participant ids name files: letters, digits and '-' (no '_', which separates the entities).
PARTICIPANT_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9-]{0,63}$"
#: Experiment, scene and probe ids: a letter or digit, then letters, digits, '_', '.' or '-'.
SAFE_ID = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
#: Ids in rows may be longer: a grid point's id is its grid's id plus `_<k>`.
ROW_ID = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$"
