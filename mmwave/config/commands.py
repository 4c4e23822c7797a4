"""The TI mmWave SDK CLI commands: one declaration each, in one table.

Each :class:`Command` names the CLI command, the dataclass it fills and the
:class:`RadarConfig <mmwave.config.RadarConfig>` field that holds it, and lists its values
in ``.cfg`` order as :class:`Field` s: TI's name of the value, the attribute it fills,
integer or not, the ``.cfg`` unit (scale to SI), and the first SDK form that has it
(``subFrameIdx`` arrived with SDK 2.x, ``cfarCfg peakGrouping`` with SDK 3.x). The
parser (:mod:`.parse`), the writer (:mod:`.write`) and the dataclasses' precision
(:class:`_Quantized`) all read this table; nothing else spells a command's grammar.

Field order of every command: TI mmWave SDK user guide, "Configuration (.cfg) File
Format", as collected in formats.md section 2, checked against the real files in
``../shared/samples/cfg``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

from ..errors import ConfigError
from .units import GHZ, HZ, KHZ_PER_US, KSPS, MHZ_PER_US, MS, US, format_value, quantize

__all__ = ["Field", "Command", "TABLE", "COMMANDS", "TOLERATED", "CONTROL",
           "ChannelCfg", "AdcCfg", "AdcBufCfg", "Profile", "Chirp", "FrameCfg", "LowPower",
           "LvdsStreamCfg", "CfarCfg", "CfarFovCfg", "AoaFovCfg", "MultiObjBeamForming",
           "ClutterRemoval", "RangeBiasRxPhase", "RawCommand"]


# ------------------------------------------------------------------------ the spec


@dataclass(frozen=True)
class Field:
    """One value of a CLI command.

    Parameters
    ----------
    name : str
        TI's name of the value (errors name it as ``"profileCfg.numAdcSamples"``).
    attr : str or None
        The dataclass attribute it fills; None where the command is that one value
        (``dfeDataOutputMode``).
    kind : type
        ``int`` (the text must hold an integer) or ``float``.
    unit : float, optional
        Scale from the ``.cfg`` unit to SI (:mod:`.units`). A value with a unit is kept
        at 12 significant digits in it; a plain number (no unit) is kept as parsed.
    since : int
        The first SDK form (1, 2 or 3) that has the value. In an older form it is
        absent and the attribute is None (``subFrameIdx``: ``since=2``).
    codes : dict, optional
        The text holds a code for the value (``adcCfg numADCBits`` 0, 1, 2 for 12, 14,
        16 bits); ``code_unit`` names the unit of the decoded values in errors.
    """

    name: str
    attr: str | None
    kind: type = float
    unit: float | None = None
    since: int = 1
    codes: dict | None = None
    code_unit: str = ""


@dataclass(frozen=True)
class Command:
    """One TI CLI command: its name, what it fills and its values in ``.cfg`` order.

    Parameters
    ----------
    name : str
        The CLI command (``"profileCfg"``).
    key : str
        The :class:`RadarConfig` field that holds it (a tuple when ``repeatable``).
    cls : type or None
        The dataclass built from the fields (keyword arguments by ``Field.attr``);
        None where the command is one value (``dfeDataOutputMode``).
    fields : tuple of Field
        The values of the newest form, in ``.cfg`` order.
    repeatable : bool
        The command may appear several times (``profileCfg``, ``chirpCfg``, ...); its
        lines are keyed ``"name#i"``. Otherwise a second line is an error.
    required : bool
        A configuration without it is refused.
    default : callable, optional
        Builds the value used where the command is absent (``adcbufCfg``).
    read, write : callable, optional
        For a command whose values are not a fixed list (``compRangeBiasAndRxChanPhase``):
        ``read(args, path, line) -> object`` and ``write(object) -> tokens``.
    """

    name: str
    key: str
    cls: type | None
    fields: tuple[Field, ...] = ()
    repeatable: bool = False
    required: bool = False
    default: Callable | None = None
    read: Callable | None = None
    write: Callable | None = None

    def __post_init__(self):
        if self.cls is not None and issubclass(self.cls, _Quantized):
            self.cls._units = tuple((f.attr, f.unit) for f in self.fields if f.unit is not None)

    @cached_property
    def forms(self) -> dict[int, tuple[Field, ...]]:
        """``{value count: fields}`` of each SDK form of the command (SDK 1.x, 2.x, 3.x)."""
        out: dict[int, tuple[Field, ...]] = {}
        for sdk in (1, 2, 3):
            fs = tuple(f for f in self.fields if f.since <= sdk)
            out.setdefault(len(fs), fs)
        return out


class _Quantized:
    """Base of the command dataclasses: values with a ``.cfg`` unit (as the table
    declares them, see :attr:`Field.unit`) are rounded to 12 significant digits in that
    unit on construction, so that writing and parsing again gives the same floats."""

    _units: ClassVar[tuple[tuple[str, float], ...]] = ()

    def __post_init__(self):
        for name, scale in self._units:
            object.__setattr__(self, name, quantize(getattr(self, name), scale))


# --------------------------------------------------------------------- the values


@dataclass(frozen=True)
class ChannelCfg(_Quantized):
    """``channelCfg rxChannelEn txChannelEn cascading`` (bit masks)."""

    rx_mask: int = 15
    tx_mask: int = 7
    cascading: int = 0


@dataclass(frozen=True)
class AdcCfg(_Quantized):
    """``adcCfg numADCBits adcOutputFmt``.

    ``num_bits`` is 12, 14 or 16 (the .cfg codes 0, 1, 2); ``output_fmt`` is 0 real,
    1 complex 1x, 2 complex 2x.
    """

    num_bits: int = 16
    output_fmt: int = 1


@dataclass(frozen=True)
class AdcBufCfg(_Quantized):
    """``adcbufCfg [subFrameIdx] adcOutputFmt SampleSwap ChanInterleave ChirpThreshold``.

    ``output_fmt`` 0 complex, 1 real; ``sample_swap`` 0: I in LSB / Q in MSB, 1: Q in LSB
    / I in MSB; ``chan_interleave`` 0 interleaved (xWR14xx only), 1 non-interleaved.
    ``subframe`` is None for the SDK 1.x form without the sub-frame argument.
    """

    output_fmt: int = 0
    sample_swap: int = 1
    chan_interleave: int = 1
    chirp_threshold: int = 1
    subframe: int | None = -1


@dataclass(frozen=True)
class Profile(_Quantized):
    """``profileCfg``: one chirp profile, in SI units."""

    profile_id: int
    start_freq_hz: float
    idle_time_s: float
    adc_start_time_s: float
    ramp_end_time_s: float
    tx_out_power: int
    tx_phase_shifter: int
    freq_slope_hz_per_s: float
    tx_start_time_s: float
    num_adc_samples: int
    sample_rate_hz: float
    hpf_corner_freq1: int
    hpf_corner_freq2: int
    rx_gain_db: int


@dataclass(frozen=True)
class Chirp(_Quantized):
    """``chirpCfg``: chirps ``start_idx..end_idx`` of ``profile_id``, with variations."""

    start_idx: int
    end_idx: int
    profile_id: int
    start_freq_var_hz: float
    freq_slope_var_hz_per_s: float
    idle_time_var_s: float
    adc_start_time_var_s: float
    tx_mask: int


@dataclass(frozen=True)
class FrameCfg(_Quantized):
    """``frameCfg chirpStartIdx chirpEndIdx numLoops numFrames framePeriodicity
    triggerSelect frameTriggerDelay`` (periods in seconds)."""

    chirp_start_idx: int
    chirp_end_idx: int
    num_loops: int
    num_frames: int
    frame_period_s: float
    trigger_select: int = 1
    trigger_delay_s: float = 0.0


@dataclass(frozen=True)
class LowPower(_Quantized):
    """``lowPower dontCare adcMode`` (adcMode 0 regular, 1 low power)."""

    dont_care: int = 0
    adc_mode: int = 0


@dataclass(frozen=True)
class LvdsStreamCfg(_Quantized):
    """``lvdsStreamCfg subFrameIdx enableHeader dataFmt enableSW``.

    ``data_fmt`` 0 off, 1 ADC, 2 CP_ADC_CQ; a header makes the DCA1000 data-separated.
    """

    subframe: int
    enable_header: int
    data_fmt: int
    enable_sw: int


@dataclass(frozen=True)
class CfarCfg(_Quantized):
    """``cfarCfg [subFrameIdx] procDirection mode noiseWin guardLen divShift cyclic
    threshold [peakGrouping]``.

    ``direction`` 0 range, 1 Doppler; ``mode`` 0 CA, 1 CAGO, 2 CASO. ``threshold`` is in
    dB for the SDK 3.x form (the one with ``peak_grouping``) and in the firmware's
    fixed-point CFAR scale for older forms; see ``threshold_db``.
    """

    direction: int
    mode: int
    noise_win: int
    guard_len: int
    div_shift: int
    cyclic: int
    threshold: float
    peak_grouping: int | None = None
    subframe: int | None = -1

    @property
    def threshold_db(self) -> float | None:
        """Threshold in dB, or None where the .cfg form does not state it in dB."""
        return self.threshold if self.peak_grouping is not None else None


@dataclass(frozen=True)
class CfarFovCfg(_Quantized):
    """``cfarFovCfg subFrameIdx procDirection min max`` (metres or m/s)."""

    subframe: int
    direction: int
    min: float
    max: float


@dataclass(frozen=True)
class AoaFovCfg(_Quantized):
    """``aoaFovCfg subFrameIdx minAzimuthDeg maxAzimuthDeg minElevationDeg maxElevationDeg``."""

    subframe: int
    min_azimuth_deg: float
    max_azimuth_deg: float
    min_elevation_deg: float
    max_elevation_deg: float


@dataclass(frozen=True)
class MultiObjBeamForming(_Quantized):
    """``multiObjBeamForming [subFrameIdx] enabled threshold`` (threshold 0..1)."""

    enabled: int
    threshold: float
    subframe: int | None = -1


@dataclass(frozen=True)
class ClutterRemoval(_Quantized):
    """``clutterRemoval [subFrameIdx] enabled``."""

    enabled: int
    subframe: int | None = -1


@dataclass(frozen=True)
class RangeBiasRxPhase:
    """``compRangeBiasAndRxChanPhase rangeBias re im re im ...``.

    ``rx_phase`` holds one complex coefficient per virtual antenna (TX-major, as the
    SDK lists them).
    """

    range_bias_m: float
    rx_phase: tuple[complex, ...]

    def __post_init__(self):
        # kept at the text's precision, as every other number (units.quantize): 12
        # significant digits, what format_value writes back, so that a file round-trips
        object.__setattr__(self, "range_bias_m", quantize(self.range_bias_m))
        object.__setattr__(self, "rx_phase", tuple(complex(quantize(complex(z).real), quantize(complex(z).imag))
                                                   for z in self.rx_phase))


@dataclass(frozen=True)
class RawCommand:
    """A command kept as text: tolerated or unknown, round-tripped, not interpreted.

    ``after`` anchors it in the file: the key of the interpreted command it followed
    (``"lowPower"``, ``"cfarCfg#1"``; ``""`` before any), so that ``to_ti_cfg`` writes
    it back in the same place. ``None`` (the default) writes it at the end.
    """

    name: str
    args: tuple[str, ...]
    after: str | None = None


# ------------------------------------------------ compRangeBiasAndRxChanPhase (variadic)


def _read_range_bias(args, path, line) -> RangeBiasRxPhase:
    name = "compRangeBiasAndRxChanPhase"
    try:
        vals = [float(a) for a in args]
    except ValueError:
        raise ConfigError(f"{name} values must be numbers", path=path, line=line,
                          field=name) from None
    if not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{name} values must be finite numbers", path=path, line=line,
                          field=name)
    if len(vals) < 1 or (len(vals) - 1) % 2:
        raise ConfigError(f"{name} takes a range bias and re/im pairs (an odd count), "
                          f"found {len(vals)} values", path=path, line=line, field=name)
    pairs = tuple(complex(vals[i], vals[i + 1]) for i in range(1, len(vals), 2))
    return RangeBiasRxPhase(vals[0], pairs)


def _write_range_bias(r: RangeBiasRxPhase) -> list[str]:
    out = [format_value(r.range_bias_m)]
    for z in r.rx_phase:
        out += [format_value(z.real), format_value(z.imag)]
    return out


# ---------------------------------------------------------------------- the table

_SUB = Field("subFrameIdx", "subframe", int, since=2)  # absent in the SDK 1.x forms

#: Every interpreted command, in the order ``to_ti_cfg`` writes them.
TABLE: tuple[Command, ...] = (
    Command("dfeDataOutputMode", "dfe_output_mode", None, (
        Field("modeType", None, int),)),
    Command("channelCfg", "channel", ChannelCfg, (
        Field("rxChannelEn", "rx_mask", int), Field("txChannelEn", "tx_mask", int),
        Field("cascading", "cascading", int)), required=True),
    Command("adcCfg", "adc", AdcCfg, (
        Field("numADCBits", "num_bits", int, codes={0: 12, 1: 14, 2: 16}, code_unit="bit"),
        Field("adcOutputFmt", "output_fmt", int)), required=True),
    Command("adcbufCfg", "adcbuf", AdcBufCfg, (
        _SUB, Field("adcOutputFmt", "output_fmt", int), Field("SampleSwap", "sample_swap", int),
        Field("ChanInterleave", "chan_interleave", int),
        Field("ChirpThreshold", "chirp_threshold", int)), default=AdcBufCfg),
    Command("profileCfg", "profiles", Profile, (
        Field("profileId", "profile_id", int),
        Field("startFreq", "start_freq_hz", unit=GHZ),
        Field("idleTime", "idle_time_s", unit=US),
        Field("adcStartTime", "adc_start_time_s", unit=US),
        Field("rampEndTime", "ramp_end_time_s", unit=US),
        Field("txOutPower", "tx_out_power", int),
        Field("txPhaseShifter", "tx_phase_shifter", int),
        Field("freqSlopeConst", "freq_slope_hz_per_s", unit=MHZ_PER_US),
        Field("txStartTime", "tx_start_time_s", unit=US),
        Field("numAdcSamples", "num_adc_samples", int),
        Field("digOutSampleRate", "sample_rate_hz", unit=KSPS),
        Field("hpfCornerFreq1", "hpf_corner_freq1", int),
        Field("hpfCornerFreq2", "hpf_corner_freq2", int),
        Field("rxGain", "rx_gain_db", int)), repeatable=True),
    Command("chirpCfg", "chirps", Chirp, (
        Field("startIdx", "start_idx", int), Field("endIdx", "end_idx", int),
        Field("profileId", "profile_id", int),
        Field("startFreqVar", "start_freq_var_hz", unit=HZ),
        Field("freqSlopeVar", "freq_slope_var_hz_per_s", unit=KHZ_PER_US),
        Field("idleTimeVar", "idle_time_var_s", unit=US),
        Field("adcStartTimeVar", "adc_start_time_var_s", unit=US),
        Field("txEnable", "tx_mask", int)), repeatable=True),
    Command("frameCfg", "frame", FrameCfg, (
        Field("chirpStartIdx", "chirp_start_idx", int), Field("chirpEndIdx", "chirp_end_idx", int),
        Field("numLoops", "num_loops", int), Field("numFrames", "num_frames", int),
        Field("framePeriodicity", "frame_period_s", unit=MS),
        Field("triggerSelect", "trigger_select", int),
        Field("frameTriggerDelay", "trigger_delay_s", unit=MS)), required=True),
    Command("lowPower", "low_power", LowPower, (
        Field("dontCare", "dont_care", int), Field("adcMode", "adc_mode", int))),
    Command("cfarCfg", "cfar", CfarCfg, (
        _SUB, Field("procDirection", "direction", int), Field("mode", "mode", int),
        Field("noiseWin", "noise_win", int), Field("guardLen", "guard_len", int),
        Field("divShift", "div_shift", int), Field("cyclic", "cyclic", int),
        Field("threshold", "threshold"),
        Field("peakGrouping", "peak_grouping", int, since=3)), repeatable=True),
    Command("multiObjBeamForming", "multi_obj_beamforming", MultiObjBeamForming, (
        _SUB, Field("enabled", "enabled", int), Field("threshold", "threshold"))),
    Command("clutterRemoval", "clutter_removal", ClutterRemoval, (
        _SUB, Field("enabled", "enabled", int))),
    Command("lvdsStreamCfg", "lvds_stream", LvdsStreamCfg, (
        Field("subFrameIdx", "subframe", int), Field("enableHeader", "enable_header", int),
        Field("dataFmt", "data_fmt", int), Field("enableSW", "enable_sw", int))),
    Command("compRangeBiasAndRxChanPhase", "range_bias_rx_phase", RangeBiasRxPhase,
            read=_read_range_bias, write=_write_range_bias),
    Command("aoaFovCfg", "aoa_fov", AoaFovCfg, (
        Field("subFrameIdx", "subframe", int), Field("minAzimuthDeg", "min_azimuth_deg"),
        Field("maxAzimuthDeg", "max_azimuth_deg"), Field("minElevationDeg", "min_elevation_deg"),
        Field("maxElevationDeg", "max_elevation_deg"))),
    Command("cfarFovCfg", "cfar_fov", CfarFovCfg, (
        Field("subFrameIdx", "subframe", int), Field("procDirection", "direction", int),
        Field("min", "min"), Field("max", "max")), repeatable=True),
)

COMMANDS: dict[str, Command] = {c.name: c for c in TABLE}

# Commands that are recognised and kept as text (SDK 1.x..3.x OOB demo, monitors,
# advanced frames, and TI's people-tracking demos that share the CLI).
TOLERATED = frozenset("""
guiMonitor calibDcRangeSig extendedMaxVelocity bpmCfg nearFieldCfg
measureRangeBiasAndRxChanPhase CQRxSatMonitor CQSigImgMonitor analogMonitor calibData
peakGrouping advFrameCfg subFrameCfg configDataPort queryDemoStatus idlePowerCycle
antGeometry0 antGeometry1 antPhaseRot fovCfg
dynamicRACfarCfg staticRACfarCfg dynamicRangeAngleCfg dynamic2DAngleCfg
staticRangeAngleCfg staticBoundaryBox boundaryBox sensorPosition gatingParam
stateParam allocationParam maxAcceleration trackingCfg presenceBoundaryBox
fineMotionCfg clusterCfg mpdBoundaryBox sensorPositionCfg
""".split())

# Commands with no effect on the configuration itself.
CONTROL = frozenset({"sensorStop", "sensorStart", "flushCfg", "baudRate"})
