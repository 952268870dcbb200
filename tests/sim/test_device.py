"""sim.device: the CUDA variant and device when there is a GPU, the CPU otherwise, and the override."""

import pytest

from sim import device


@pytest.mark.parametrize("want, have_cuda, expected", [
    ("auto", True, "cuda"), ("auto", False, "cpu"), ("cpu", True, "cpu"), ("cuda", True, "cuda")])
def test_choice(want, have_cuda, expected):
    assert device.choose(want, have_cuda) == expected


def test_cuda_requested_without_a_gpu_is_an_error():
    with pytest.raises(RuntimeError, match="no CUDA device"):
        device.choose("cuda", False)


def test_override_from_the_environment(monkeypatch):
    monkeypatch.setenv("MILLIPCD_SIM_DEVICE", " CPU ")
    assert device.requested() == "cpu" and device.sim_device() == "cpu"
    assert str(device.torch_device()) == "cpu"
    monkeypatch.setenv("MILLIPCD_SIM_DEVICE", "tpu")
    with pytest.raises(ValueError, match="MILLIPCD_SIM_DEVICE must be auto, cpu or cuda"):
        device.requested()


def test_variant_follows_the_device():
    pytest.importorskip("mitsuba", reason="the simulator needs Mitsuba")
    import torch

    from sim.fmcw import Synthesizer
    from millipcd.radar import IWR6843ISK

    expected = device.CUDA_VARIANT if torch.cuda.is_available() else device.LLVM_VARIANT
    assert device.set_mitsuba_variant() == expected
    assert Synthesizer(IWR6843ISK).device.type == ("cuda" if torch.cuda.is_available() else "cpu")
