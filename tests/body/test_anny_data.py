import torch

from humanscene.body.anny_data import anny_model, anny_model_data_path


def test_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("HUMANSCENE_CACHE", str(tmp_path / "cache"))
    assert anny_model_data_path().parent == tmp_path / "cache"
    assert (tmp_path / "cache").is_dir()


def test_the_cached_model_is_posed_smpl_style(anny_body):
    model = anny_model()
    with torch.no_grad():
        rest = model(None, None)["vertices"][0]
    assert rest.shape == (13718, 3)
    assert torch.allclose(rest, anny_body.model(None, None)["vertices"][0])
