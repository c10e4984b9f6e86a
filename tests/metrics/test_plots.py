import copy
import io

from PIL import Image

from humanscene.data.synth import SynthDataset
from humanscene.metrics.evaluator import Evaluator
from humanscene.metrics.plots import evaluation_plots


def test_three_plots_of_an_evaluation(synth_root, anny_body):
    data = SynthDataset(synth_root, "all")
    evaluator = Evaluator(anny_body, physical=False)
    for i in range(3):
        scene = data.scene(i)
        evaluator.add(copy.deepcopy(scene), scene, seconds=0.1 * (i + 1))
    plots = evaluation_plots(evaluator, {"truth": evaluator.summary()})
    assert set(plots) == {"per_category.png", "errors.png", "time_vs_iou.png"}
    for data in plots.values():
        assert Image.open(io.BytesIO(data)).size[0] > 300
