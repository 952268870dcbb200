"""Radar configuration files -> RadarConfig: TI mmWave CLI ``.cfg`` and mmWave Studio ``*.mmwave.json``.

A ``.cfg`` is what the out-of-box demo's CLI port reads, one command per line (``%`` starts a comment).
``TiCfg`` keeps every line in order, so a file is written back as read; commands this module does not
interpret (cfarCfg, aoaFovCfg, ...) are kept verbatim, and those it knows have their argument count
checked. Only the RF commands (channelCfg, adcCfg, adcbufCfg, profileCfg, chirpCfg, frameCfg,
dfeDataOutputMode) become the RadarConfig. Units in the files: GHz, us, MHz/us, ksps, ms.
profileCfg's hpfCornerFreq1 and hpfCornerFreq2 are codes 0-3 of the IF high-pass corners
(``HPF1_CORNERS_HZ``, ``HPF2_CORNERS_HZ``; mmWave SDK mmwavelink ``rl_sensor.h``, ``rlProfileCfg_t``):
they become ``RadarConfig.hpf1_corner`` and ``hpf2_corner`` [Hz].

Antennas: the board is an IWR6843ISK, so antenna positions come from ``millipcd.radar.IWR6843ISK``.
``tx_positions`` always holds the three physical TX (TX1..TX3), and ``tx_order`` the physical TX each
chirp of a loop fires (bit k of the chirp's txEnable -> TX k+1); ``rx_positions`` holds the enabled RX.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hardware.dca1000 import AdcFormat
from millipcd.radar import IWR6843ISK, RadarConfig

# Argument counts of the SDK 3.x out-of-box demo commands (a set where SDK versions differ).
ARG_COUNTS: dict[str, set[int]] = {
    "sensorStop": {0}, "flushCfg": {0}, "sensorStart": {0, 1}, "dfeDataOutputMode": {1},
    "channelCfg": {3}, "adcCfg": {2}, "adcbufCfg": {5}, "profileCfg": {14}, "chirpCfg": {8},
    "frameCfg": {7}, "lowPower": {2}, "guiMonitor": {7}, "cfarCfg": {8, 9}, "multiObjBeamForming": {3},
    "calibDcRangeSig": {5}, "clutterRemoval": {2}, "aoaFovCfg": {5}, "cfarFovCfg": {4},
    "compRangeBiasAndRxChanPhase": {25}, "measureRangeBiasAndRxChanPhase": {3}, "extendedMaxVelocity": {2},
    "CQRxSatMonitor": {5}, "CQSigImgMonitor": {3}, "analogMonitor": {2}, "lvdsStreamCfg": {4},
    "bpmCfg": {4}, "calibData": {3}, "triggerMode": {1},
}
ISK_BAND_HZ = (60e9, 64e9)
# IF high-pass corners [Hz] by profileCfg code 0..3 (mmwavelink rl_sensor.h, rlProfileCfg_t.hpfCornerFreq1/2)
HPF1_CORNERS_HZ = (175e3, 235e3, 350e3, 700e3)
HPF2_CORNERS_HZ = (350e3, 700e3, 1.4e6, 2.8e6)


@dataclass(frozen=True)
class RadarSetup:
    """What a configuration file says about a recording.

    Attributes:
        radar: chirp parameters and antenna layout.
        adc_format: how the DCA1000 file lays out samples, as far as the configuration tells.
        num_frames: frames the radar was told to record (0 = until stopped).
        source: the file it came from.
    """

    radar: RadarConfig
    adc_format: AdcFormat
    num_frames: int
    source: str


@dataclass
class CfgCommand:
    """One line of a .cfg: ``name`` and its ``args`` as written; ``line`` is 1-based (0 if built in code).
    A comment or blank line has ``name == ""`` and its text in ``raw``."""

    name: str
    args: list[str] = field(default_factory=list)
    line: int = 0
    raw: str = ""

    def text(self) -> str:
        return self.raw if not self.name else " ".join([self.name, *self.args])


def _fmt(x: float) -> str:
    """A number as the CLI writes it: shortest decimal that reads back to the same float."""
    return repr(float(x)) if float(x) != int(x) else str(int(x))


class TiCfg:
    """A parsed mmWave CLI configuration. ``TiCfg.read(path)`` / ``TiCfg.parse(text)``; ``.setup()``."""

    def __init__(self, commands: list[CfgCommand], source: str = "<cfg>"):
        self.commands = commands
        self.source = source

    # ---- reading -------------------------------------------------------------------------------
    @classmethod
    def read(cls, path) -> "TiCfg":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such configuration file")
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a text .cfg file") from None
        return cls.parse(text, source=str(path))

    @classmethod
    def parse(cls, text: str, source: str = "<cfg>") -> "TiCfg":
        commands = []
        for n, line in enumerate(text.splitlines(), start=1):
            stripped = line.strip()
            if not stripped or stripped.startswith("%"):
                commands.append(CfgCommand("", line=n, raw=line.rstrip()))
                continue
            name, *args = stripped.split()
            counts = ARG_COUNTS.get(name)
            if counts is not None and len(args) not in counts:
                want = " or ".join(str(c) for c in sorted(counts))
                raise ValueError(f"{source}:{n}: {name} takes {want} arguments, got {len(args)}")
            commands.append(CfgCommand(name, args, n))
        return cls(commands, source)

    def find(self, name: str) -> list[CfgCommand]:
        return [c for c in self.commands if c.name == name]

    def _one(self, name: str) -> CfgCommand:
        found = self.find(name)
        if not found:
            raise ValueError(f"{self.source}: no {name} command")
        return found[-1]  # the firmware applies the last one

    def _num(self, cmd: CfgCommand, i: int, what: str, kind=float, lo=None, hi=None):
        try:
            text = cmd.args[i]
            v = int(text, 0) if kind is int else float(text)
        except ValueError:
            raise ValueError(f"{self.source}:{cmd.line}: {cmd.name} {what} must be a number, got {cmd.args[i]!r}") from None
        if (lo is not None and v < lo) or (hi is not None and v > hi) or not np.isfinite(v):
            raise ValueError(f"{self.source}:{cmd.line}: {cmd.name} {what} = {v} is out of range [{lo}, {hi}]")
        return v

    # ---- interpretation --------------------------------------------------------------------------
    def setup(self) -> RadarSetup:
        """The RadarConfig and ADC format this configuration produces (raises ValueError naming the line)."""
        mode = self._one("dfeDataOutputMode")
        if self._num(mode, 0, "modeType", int) != 1:
            raise ValueError(f"{self.source}:{mode.line}: only dfeDataOutputMode 1 (frame mode) is supported")
        ch = self._one("channelCfg")
        rx_mask = self._num(ch, 0, "rxChannelEn", int, 1, 0xF)
        tx_mask = self._num(ch, 1, "txChannelEn", int, 1, 0x7)
        adc = self._one("adcCfg")
        if self._num(adc, 0, "numADCBits", int, 0, 2) != 2:
            raise ValueError(f"{self.source}:{adc.line}: only 16-bit ADC output (adcCfg 2 ...) is supported")
        real = self._num(adc, 1, "adcOutputFmt", int, 0, 2) == 0
        fmt = AdcFormat("iiqq")
        if real:
            fmt = AdcFormat("real")
        for buf in self.find("adcbufCfg"):
            if self._num(buf, 1, "adcOutputFmt", int, 0, 1) == 1:
                fmt = AdcFormat("real")
            elif self._num(buf, 2, "SampleSwap", int, 0, 1) == 1:
                fmt = AdcFormat("qqii")  # the demo's ADC buffer has Q in the LSBs: LVDS data comes I/Q swapped
            if self._num(buf, 3, "ChanInterleave", int, 0, 1) == 0:
                raise ValueError(f"{self.source}:{buf.line}: interleaved channels (ChanInterleave 0) are not "
                                 "supported by xWR68xx")

        profiles = {int(self._num(p, 0, "profileId", int, 0, 3)): p for p in self.find("profileCfg")}
        chirps: dict[int, tuple[int, CfgCommand]] = {}
        for c in self.find("chirpCfg"):
            a = self._num(c, 0, "startIdx", int, 0, 511)
            b = self._num(c, 1, "endIdx", int, a, 511)
            prof = self._num(c, 2, "profileId", int, 0, 3)
            if prof not in profiles:
                raise ValueError(f"{self.source}:{c.line}: chirpCfg uses profile {prof}, which no profileCfg defines")
            for k, what in zip(range(3, 7), ("startFreqVar", "freqSlopeVar", "idleTimeVar", "adcStartTimeVar")):
                if self._num(c, k, what) != 0:
                    raise ValueError(f"{self.source}:{c.line}: per-chirp variations ({what} != 0) are not supported")
            en = self._num(c, 7, "txEnable", int, 0, 7)
            if en not in (1, 2, 4):
                raise ValueError(f"{self.source}:{c.line}: txEnable {en} must enable exactly one TX (TDM MIMO)")
            if not en & tx_mask:
                raise ValueError(f"{self.source}:{c.line}: txEnable {en} uses a TX not enabled by channelCfg ({tx_mask})")
            for i in range(a, b + 1):
                chirps[i] = (en.bit_length() - 1, c)

        fr = self._one("frameCfg")
        first = self._num(fr, 0, "chirpStartIdx", int, 0, 511)
        last = self._num(fr, 1, "chirpEndIdx", int, first, 511)
        loops = self._num(fr, 2, "numLoops", int, 1, 255)
        frames = self._num(fr, 3, "numFrames", int, 0, 65535)
        period_ms = self._num(fr, 4, "framePeriodicity", float, 1e-3, 1e4)
        missing = [i for i in range(first, last + 1) if i not in chirps]
        if missing:
            raise ValueError(f"{self.source}:{fr.line}: frameCfg uses chirp {missing[0]}, which no chirpCfg defines")
        used_profiles = {int(chirps[i][1].args[2], 0) for i in range(first, last + 1)}
        if len(used_profiles) != 1:
            raise ValueError(f"{self.source}:{fr.line}: the frame mixes profiles {sorted(used_profiles)}; one is supported")
        p = profiles[used_profiles.pop()]
        start_ghz = self._num(p, 1, "startFreq", float, *(f / 1e9 for f in ISK_BAND_HZ))
        idle_us = self._num(p, 2, "idleTime", float, 0, 5242)
        adc_start_us = self._num(p, 3, "adcStartTime", float, 0, 4096)
        ramp_us = self._num(p, 4, "rampEndTime", float, 1, 5242)
        slope = self._num(p, 7, "freqSlopeConst", float, 1e-3, 300)
        samples = self._num(p, 9, "numAdcSamples", int, 2, 1024)
        ksps = self._num(p, 10, "digOutSampleRate", float, 100, 25000)
        hpf = (HPF1_CORNERS_HZ[self._num(p, 11, "hpfCornerFreq1", int, 0, 3)],
               HPF2_CORNERS_HZ[self._num(p, 12, "hpfCornerFreq2", int, 0, 3)])
        end_hz = start_ghz * 1e9 + slope * 1e12 * ramp_us / 1e6
        if end_hz > ISK_BAND_HZ[1] + 1e6:
            raise ValueError(f"{self.source}:{p.line}: the ramp ends at {end_hz / 1e9:.3f} GHz, beyond the "
                             f"IWR6843's {ISK_BAND_HZ[1] / 1e9:.0f} GHz")
        try:
            radar = make_radar(start_ghz, slope, ksps, samples, loops, idle_us, adc_start_us, ramp_us, period_ms,
                               [chirps[i][0] for i in range(first, last + 1)], rx_mask, hpf)
        except ValueError as e:
            raise ValueError(f"{self.source}:{p.line}: {e}") from None
        return RadarSetup(radar, fmt, int(frames), self.source)

    # ---- writing --------------------------------------------------------------------------------
    def text(self) -> str:
        return "\n".join(c.text() for c in self.commands) + "\n"

    def write(self, path) -> None:
        Path(path).write_text(self.text())

    def lines_to_send(self) -> list[str]:
        """The command lines a board's CLI port must receive (comments and blanks left out)."""
        return [c.text() for c in self.commands if c.name]


def make_radar(start_ghz, slope_mhz_us, ksps, samples, loops, idle_us, adc_start_us, ramp_us, period_ms,
               tx_order, rx_mask, hpf=(HPF1_CORNERS_HZ[0], HPF2_CORNERS_HZ[0])) -> RadarConfig:
    """RadarConfig in SI units from TI's units (GHz, MHz/us, ksps, us, ms); IWR6843ISK antennas; ``hpf`` the
    two IF high-pass corners [Hz].

    Unit conversions divide by powers of ten where TI's unit is smaller than SI, so that a value written
    with ``_fmt`` reads back to the identical float.
    """
    rx = IWR6843ISK.rx_positions[[j for j in range(4) if rx_mask >> j & 1]]
    return RadarConfig(
        start_frequency=start_ghz * 1e9, slope=slope_mhz_us * 1e12, sample_rate=ksps * 1e3,
        num_samples=samples, num_loops=loops, idle_time=idle_us / 1e6, adc_start_time=adc_start_us / 1e6,
        ramp_end_time=ramp_us / 1e6, frame_period=period_ms / 1e3, tx_order=tuple(tx_order),
        tx_positions=IWR6843ISK.tx_positions, rx_positions=rx, name="IWR6843ISK",
        hpf1_corner=float(hpf[0]), hpf2_corner=float(hpf[1]))


def hpf_codes(radar: RadarConfig) -> tuple[int, int]:
    """profileCfg's (hpfCornerFreq1, hpfCornerFreq2) codes of ``radar``'s corners (ValueError if TI has none)."""
    codes = []
    for name, table in (("hpf1_corner", HPF1_CORNERS_HZ), ("hpf2_corner", HPF2_CORNERS_HZ)):
        v = getattr(radar, name)
        hits = [k for k, c in enumerate(table) if abs(c - v) <= 1e-6 * c]
        if not hits:
            raise ValueError(f"{name} = {v / 1e3:g} kHz is not one of TI's corners "
                             f"({', '.join(f'{c / 1e3:g}' for c in table)} kHz)")
        codes.append(hits[0])
    return codes[0], codes[1]


def _rx_mask(radar: RadarConfig) -> int:
    mask = 0
    for p in radar.rx_positions:
        hits = np.flatnonzero(np.abs(IWR6843ISK.rx_positions - p).max(axis=1) < 1e-9)
        if hits.size != 1:
            raise ValueError(f"RX position {p.tolist()} is not one of the IWR6843ISK's")
        mask |= 1 << int(hits[0])
    return mask


def radar_to_cfg(radar: RadarConfig, num_frames: int = 0, lvds: bool = False) -> TiCfg:
    """A complete out-of-box-demo .cfg for ``radar`` (IWR6843ISK antennas), points + stats on the UART.

    ``lvds=True`` also streams raw ADC over LVDS to a DCA1000 (the demo then swaps I/Q, see dca1000.py).
    """
    if not np.allclose(radar.tx_positions, IWR6843ISK.tx_positions):
        raise ValueError("radar_to_cfg: TX positions are not the IWR6843ISK's")
    tx_mask = 0
    for t in radar.tx_order:
        tx_mask |= 1 << t
    us = lambda s: _fmt(round(s * 1e6, 9))  # noqa: E731  (seconds -> us, exact for values given in us)
    try:
        hpf1, hpf2 = hpf_codes(radar)
    except ValueError as e:
        raise ValueError(f"radar_to_cfg: {e}") from None
    lines = [
        "% written by millipcd (hardware.ticfg.radar_to_cfg)",
        "sensorStop", "flushCfg", "dfeDataOutputMode 1",
        f"channelCfg {_rx_mask(radar)} {tx_mask} 0", "adcCfg 2 1", "adcbufCfg -1 0 1 1 1",
        "lowPower 0 0",
        f"profileCfg 0 {_fmt(radar.start_frequency / 1e9)} {us(radar.idle_time)} {us(radar.adc_start_time)} "
        f"{us(radar.ramp_end_time)} 0 0 {_fmt(radar.slope / 1e12)} 1 {radar.num_samples} "
        f"{_fmt(radar.sample_rate / 1e3)} {hpf1} {hpf2} 30",
        *(f"chirpCfg {i} {i} 0 0 0 0 0 {1 << t}" for i, t in enumerate(radar.tx_order)),
        f"frameCfg 0 {radar.num_tx - 1} {radar.num_loops} {num_frames} {_fmt(round(radar.frame_period * 1e3, 9))} 1 0",
        "guiMonitor -1 1 1 1 0 0 1", "cfarCfg -1 0 2 8 4 3 0 15 1", "cfarCfg -1 1 0 4 2 3 1 15 1",
        "multiObjBeamForming -1 1 0.5", "clutterRemoval -1 0", "calibDcRangeSig -1 0 -5 8 256",
        "extendedMaxVelocity -1 0", "lvdsStreamCfg -1 0 1 0" if lvds else "lvdsStreamCfg -1 0 0 0",
        "compRangeBiasAndRxChanPhase 0.0 " + " ".join(["1 0"] * 12), "measureRangeBiasAndRxChanPhase 0 1.5 0.2",
        "CQRxSatMonitor 0 3 5 121 0", "CQSigImgMonitor 0 127 4", "analogMonitor 0 0",
        "aoaFovCfg -1 -90 90 -90 90", "cfarFovCfg -1 0 0 8.92", "cfarFovCfg -1 1 -1 1.00",
        "calibData 0 0 0", "sensorStart",
    ]
    cfg = TiCfg.parse("\n".join(lines), source="<radar_to_cfg>")
    for c in cfg.commands:
        c.line = 0
    return cfg


# ---- mmWave Studio JSON --------------------------------------------------------------------------
def read_mmwave_json(path) -> RadarSetup:
    """Parse mmWave Studio's ``*.mmwave.json`` (legacy frame, TDM MIMO) into a RadarSetup."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such mmWave Studio configuration")
    try:
        doc = json.loads(path.read_text())
        dev = doc["mmWaveDevices"][0]
        rf = dev["rfConfig"]
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    except (KeyError, IndexError, TypeError):
        raise ValueError(f"{path}: not a mmWave Studio config (no mmWaveDevices[0].rfConfig)") from None

    def get(d, *keys):
        for k in keys:
            try:
                d = d[k]
            except (KeyError, IndexError, TypeError):
                raise ValueError(f"{path}: missing {'.'.join(map(str, keys))}") from None
        return d

    def num(v):
        return int(v, 0) if isinstance(v, str) else v

    if get(rf, "waveformType") != "legacyFrameChirp":
        raise ValueError(f"{path}: waveformType {rf['waveformType']!r} is not supported (legacyFrameChirp only)")
    rx_mask = num(get(rf, "rlChanCfg_t", "rxChannelEn"))
    tx_mask = num(get(rf, "rlChanCfg_t", "txChannelEn"))
    if get(rf, "rlAdcOutCfg_t", "fmt", "b2AdcBits") != 2:
        raise ValueError(f"{path}: only 16-bit ADC data (b2AdcBits 2) is supported")
    real = get(rf, "rlAdcOutCfg_t", "fmt", "b2AdcOutFmt") == 0
    frame = get(rf, "rlFrameCfg_t")
    profiles = {p["rlProfileCfg_t"]["profileId"]: p["rlProfileCfg_t"] for p in get(rf, "rlProfiles")}
    chirp_tx, chirp_profile = {}, {}
    for c in get(rf, "rlChirps"):
        c = c["rlChirpCfg_t"]
        en = num(c["txEnable"])
        if en not in (1, 2, 4) or not en & tx_mask:
            raise ValueError(f"{path}: chirp {c['chirpStartIdx']} txEnable {en:#x} must enable one enabled TX")
        for i in range(c["chirpStartIdx"], c["chirpEndIdx"] + 1):
            chirp_tx[i], chirp_profile[i] = en.bit_length() - 1, c["profileId"]
    idx = range(frame["chirpStartIdx"], frame["chirpEndIdx"] + 1)
    if any(i not in chirp_tx for i in idx) or len({chirp_profile[i] for i in idx}) != 1:
        raise ValueError(f"{path}: frame chirps {idx.start}..{idx.stop - 1} are undefined or mix profiles")
    p = profiles[chirp_profile[idx.start]]
    raw = dev.get("rawDataCaptureConfig", {})
    fmt_cfg = raw.get("rlDevDataFmtCfg_t", {})
    if fmt_cfg.get("chInterleave", 1) != 1:
        raise ValueError(f"{path}: interleaved channels (chInterleave 0) are not supported by xWR68xx")
    layout = "real" if real else ("qqii" if fmt_cfg.get("iqSwapSel", 0) else "iiqq")
    codes = (p.get("hpfCornerFreq1", 0), p.get("hpfCornerFreq2", 0))
    if not all(isinstance(c, int) and 0 <= c <= 3 for c in codes):
        raise ValueError(f"{path}: hpfCornerFreq1/2 must be codes 0-3 (got {codes[0]!r}, {codes[1]!r})")
    try:
        radar = make_radar(p["startFreqConst_GHz"], p["freqSlopeConst_MHz_usec"], p["digOutSampleRate"],
                           p["numAdcSamples"], frame["numLoops"], p["idleTimeConst_usec"],
                           p["adcStartTimeConst_usec"], p["rampEndTime_usec"], frame["framePeriodicity_msec"],
                           [chirp_tx[i] for i in idx], rx_mask, (HPF1_CORNERS_HZ[codes[0]], HPF2_CORNERS_HZ[codes[1]]))
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: missing profile field {e}") from None
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
    return RadarSetup(radar, AdcFormat(layout), int(frame.get("numFrames", 0)), str(path))


def load_setup(path) -> RadarSetup:
    """RadarSetup from a ``.cfg`` (TI CLI) or a ``.json`` (mmWave Studio, or a RadarConfig JSON)."""
    path = Path(path)
    if path.suffix.lower() != ".json":
        return TiCfg.read(path).setup()
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such configuration file")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    if isinstance(doc, dict) and "mmWaveDevices" in doc:
        return read_mmwave_json(path)
    try:
        return RadarSetup(RadarConfig.from_dict(doc), AdcFormat("iiqq"), 0, str(path))
    except (ValueError, TypeError) as e:
        raise ValueError(f"{path}: neither a mmWave Studio config nor a RadarConfig JSON ({e})") from None
