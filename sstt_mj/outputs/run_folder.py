"""Writing a run folder: configuration, time histories, summary, figures, replay and report.

A run folder holds (file names in :mod:`sstt_mj.outputs.files`)

``config.toml``
    The resolved configuration; ``sstt run --config config.toml`` repeats the run.
``histories.npz``
    Compressed NumPy archive of every time history (``np.load``); entire-structure arrays
    carry the prefix ``entire_``. Units SI; floors bottom first.
``summary.json``
    The metrics (see :mod:`sstt_mj.metrics`) and what the motion demands of the table.
``*.png``
    Interface force, top-floor responses (like the paper's Fig. 6), stroke, ground motion;
    ``hysteresis.png`` (force-drift loop per yielding story) when a story yields.
``recording.rrd``
    The rerun replay (see :mod:`sstt_mj.outputs.replay`), unless switched off.
``report.md``
    The configuration in words, warnings, the summary and the figures.

Every file is written atomically (:func:`sstt_mj.outputs.files.atomic_path`).
"""

from __future__ import annotations

from pathlib import Path

from sstt_mj.outputs import files, plots
from sstt_mj.outputs.replay import write_recording
from sstt_mj.outputs.report import write_report


def write_run(result, folder, recording: bool = True) -> Path:
    """Write everything of a run (a :class:`sstt_mj.assemble.RunResult`) into ``folder``.

    ``recording=False`` skips ``recording.rrd``. Returns the folder.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files.write_text(folder / files.CONFIG, result.config.to_toml())
    arrays = result.histories.as_arrays()
    E = result.entire
    arrays.update(entire_u=E.u, entire_v=E.v, entire_a_abs=E.a_abs,
                  entire_story_shear=E.story_shear)
    files.write_histories(folder, arrays)
    files.write_summary(folder, result.summary)
    plots.all_figures(result, folder)
    if recording:
        write_recording(result.config, arrays, result.summary, folder / files.RECORDING)
    write_report(result.config, result.summary, folder)
    return folder
