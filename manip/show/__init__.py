"""Pictures drawn from run folders and nothing else, so any run can be re-plotted or re-rendered
later: one style (`style`, its colours in `palette`), the paper's figure layouts (`figures`), sweep
maps (`sweep_figure`), offscreen MP4 with a live strip chart (`video`, `chart`, `render`), and the
lit scene of a plant that the videos and the environments' render() draw (`scene`). May import
manip.scheme1, manip.scheme2, manip.runs, manip.physics, manip.paper, manip.errors; not
manip.envs, which sits above it and renders through `scene`."""
