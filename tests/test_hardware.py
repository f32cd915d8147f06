"""The one device resolver and the machine line of the timing reports."""

import os

import pytest
import torch

from latentcgan.errors import InputError
from latentcgan.hardware import machine_description, resolve_device


def test_device_resolution_names_the_params_key():
    assert resolve_device("cpu", "train.device").type == "cpu"
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert resolve_device("auto", "optimize.device").type == expected
    if not torch.cuda.is_available():
        with pytest.raises(InputError, match="timing.device: cuda"):
            resolve_device("cuda", "timing.device")


def test_machine_description_names_cores_and_threads():
    line = machine_description(3)
    assert f"{os.cpu_count()} logical cores" in line and "3 intra-op thread(s)" in line
    assert torch.__version__ in line
