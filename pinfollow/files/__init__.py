"""Files and processes: atomic writes, CSV tables, run folders, pid files.

:mod:`.atomic` writes a file whole or not at all (temporary file, then ``os.replace``);
:mod:`.csvtable` reads numeric CSV tables with clear errors; :mod:`.runfolder` makes a run
folder one unit (staging folder, rename, ``INCOMPLETE`` marker); :mod:`.pids` tells
whether a process is alive.

Layer: imports only :mod:`pinfollow.errors`.
"""
