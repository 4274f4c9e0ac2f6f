"""Frames from ROS bags: ROS 1 ``.bag`` files and ROS 2 bag folders (``.db3`` or ``.mcap``).

Bags are read with `rosbags <https://gitlab.com/ternaris/rosbags>`_, pure Python that
needs no ROS installation: ``pip install 'gripsight[rosbag]'``. The decoding functions
(:func:`image_from_message`, :func:`compressed_image_from_message`) take any object with
the fields of ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` (rosbags and rclpy
messages alike); they need numpy and OpenCV, and rosbags-image (in the same extra) for the
encodings of :data:`LIBRARY_ENCODINGS` (16-bit grey and colour, YUV 4:2:2, Bayer, ``8UC1``,
``8UC3``).

Choosing topics
---------------
Without ``rgb_topic`` / ``depth_topic``, :class:`RosbagSource` looks at the first message
of every ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` topic:

- a **colour** topic is an ``Image`` with a colour or mono encoding (:data:`COLOUR_ENCODINGS`)
  whose name does not contain ``depth``, or a ``CompressedImage`` whose name and format do
  not say depth;
- a **depth** topic is an ``Image`` with encoding ``16UC1`` or ``32FC1``, or an image topic
  whose name contains ``depth`` and whose data is depth (a colourised depth view is
  neither).

When several fit, the colour topic is the one whose name contains ``color``, ``colour``
or ``rgb`` (then ``image_raw``), a raw ``Image`` before a ``CompressedImage``, then the
first name in alphabetical order; the depth topic is one the size of the colour images,
then one whose name contains ``aligned``, a raw ``Image`` first, then alphabetical. A
depth topic of the colour size is taken even if it is not registered to the colour
camera; depth of another size is refused (a frame holds both at the same size). The
choice is in ``info.extra``; pass the topics to override it (``depth_topic=""`` reads
colour only).

Time
----
Colour and depth are paired by their header stamps: each colour frame gets the depth
message nearest in stamp, if it is within ``tolerance_s``; otherwise its depth is None
and ``report["colour_without_depth"]`` counts it. A message whose header stamp is zero
(an unstamped driver) is placed at the time the bag recorded it instead. Frames are
yielded in header-stamp order and ``stamp_s`` counts seconds from the earliest colour
stamp; the header stamps themselves (nanoseconds, the header's clock) are kept:
:attr:`RosbagSource.stamps_ns` per frame and ``info.extra["start_stamp_ns"]``.

Camera intrinsics
-----------------
``info.intrinsics`` come from the first ``sensor_msgs/CameraInfo`` message of the colour
camera: ``camera_info_topic``, or by default the ``camera_info`` topic in the colour
topic's namespace (``/camera/color/camera_info`` for ``/camera/color/image_raw`` and for
its ``/compressed`` transport). ``K`` gives fx, fy, cx, cy; for a rectified colour topic
(its name contains ``rect``) the projection ``P`` does. Distortion is not applied. A
CameraInfo of another size than the colour images, or with a zero ``K`` (an uncalibrated
camera), is refused when named and otherwise left out with a note in
``info.extra["camera_info_note"]``.

References
----------
REP 118 (depth images: ``16UC1`` millimetres, ``32FC1`` metres), REP 117 (NaN and
infinite readings), ``sensor_msgs/Image``, ``sensor_msgs/CompressedImage``,
``sensor_msgs/JointState``, ``sensor_msgs/CameraInfo``, ``sensor_msgs/image_encodings``.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray

from gripsight.errors import InputError, SourceError
from gripsight.frames import ColourImage, DepthImage, Frame, GripperState, Intrinsics
from gripsight.sources.base import SourceInfo

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import Connection

__all__ = [
    "INSTALL_HINT",
    "IMAGE_MSGTYPE",
    "COMPRESSED_IMAGE_MSGTYPE",
    "JOINT_STATE_MSGTYPE",
    "CAMERA_INFO_MSGTYPE",
    "COLOUR_ENCODINGS",
    "LIBRARY_ENCODINGS",
    "DEPTH_ENCODINGS",
    "DEPTH_16UC1_SCALE_M",
    "ImageMessage",
    "CompressedImageMessage",
    "TopicInfo",
    "list_topics",
    "image_topics",
    "image_from_message",
    "compressed_image_from_message",
    "camera_info_topic_for",
    "intrinsics_from_camera_info",
    "RosbagSource",
]

#: What to install when rosbags is missing.
INSTALL_HINT = "pip install 'gripsight[rosbag]'"
IMAGE_MSGTYPE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE_MSGTYPE = "sensor_msgs/msg/CompressedImage"
JOINT_STATE_MSGTYPE = "sensor_msgs/msg/JointState"
CAMERA_INFO_MSGTYPE = "sensor_msgs/msg/CameraInfo"
_IMAGE_MSGTYPES = (IMAGE_MSGTYPE, COMPRESSED_IMAGE_MSGTYPE)

#: Colour encodings decoded with rosbags-image: bytes per pixel and the colour space asked
#: of it (``rgb8``, or ``mono8`` / ``bgr8`` for what gripsight then repeats or reorders).
#: 16-bit values are scaled to 8 bits (``value * 255 / 65535``); ``yuv422`` is UYVY and
#: ``yuv422_yuy2`` YUYV (``sensor_msgs/image_encodings``); ``8UC3`` names no channel order
#: and is read in OpenCV's BGR order, what cv_bridge's ``cv2_to_imgmsg`` writes from an
#: OpenCV image by default.
LIBRARY_ENCODINGS: dict[str, tuple[int, str]] = {
    "mono16": (2, "mono8"),
    "8UC1": (1, "mono8"),
    "8UC3": (3, "bgr8"),
    "rgb16": (6, "rgb8"),
    "bgr16": (6, "rgb8"),
    "rgba16": (8, "rgb8"),
    "bgra16": (8, "rgb8"),
    "yuv422": (2, "rgb8"),
    "uyvy": (2, "rgb8"),
    "yuv422_yuy2": (2, "rgb8"),
    "yuyv": (2, "rgb8"),
    **{
        f"bayer_{order}{bits}": (bits // 8, "rgb8")
        for bits in (8, 16)
        for order in ("rggb", "bggr", "gbrg", "grbg")
    },
}
_YUV422_ENCODINGS = ("yuv422", "uyvy", "yuv422_yuy2", "yuyv")
#: ``sensor_msgs/Image`` colour encodings read (mono8 is repeated into three channels,
#: alpha is dropped); those of :data:`LIBRARY_ENCODINGS` need rosbags-image.
COLOUR_ENCODINGS: tuple[str, ...] = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", *LIBRARY_ENCODINGS)
#: ``sensor_msgs/Image`` depth encodings read (REP 118).
DEPTH_ENCODINGS: tuple[str, ...] = ("16UC1", "32FC1")
#: Metres per unit of a ``16UC1`` depth image (REP 118: millimetres).
DEPTH_16UC1_SCALE_M = 0.001
#: A gap between consecutive colour stamps longer than this many median periods counts
#: as dropped frames.
GAP_FACTOR = 1.5

# bytes per pixel, channels in the result, numpy dtype of one element (little endian)
_ENCODINGS: dict[str, tuple[int, str]] = {
    "rgb8": (3, "u1"),
    "bgr8": (3, "u1"),
    "rgba8": (4, "u1"),
    "bgra8": (4, "u1"),
    "mono8": (1, "u1"),
    "16UC1": (2, "u2"),
    "32FC1": (4, "f4"),
}
_SUPPORTED_TEXT = (
    f"{', '.join(COLOUR_ENCODINGS)} (colour), 16UC1 (depth in millimetres), 32FC1 (depth in metres)"
)
_COMPRESSED_TEXT = (
    "jpeg or png (colour); '16UC1; png' or compressedDepth png (depth in millimetres)"
)
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SIGNATURE = b"\xff\xd8\xff"
#: image_transport's compressedDepth puts a 12-byte ConfigHeader (format enum and two
#: quantisation floats) before the PNG data.
_COMPRESSED_DEPTH_HEADER_BYTES = 12

_T = TypeVar("_T")


class ImageMessage(Protocol):
    """The fields of ``sensor_msgs/Image`` that decoding reads."""

    @property
    def height(self) -> int: ...
    @property
    def width(self) -> int: ...
    @property
    def encoding(self) -> str: ...
    @property
    def is_bigendian(self) -> int: ...
    @property
    def step(self) -> int: ...
    @property
    def data(self) -> Any: ...


class CompressedImageMessage(Protocol):
    """The fields of ``sensor_msgs/CompressedImage`` that decoding reads."""

    @property
    def format(self) -> str: ...
    @property
    def data(self) -> Any: ...


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Parameters
    ----------
    name : str
        Topic name, e.g. ``/camera/color/image_raw``.
    msgtype : str
        Message type in ROS 2 spelling (``sensor_msgs/msg/Image``, also for ROS 1 bags);
        ``"mixed"`` when connections of the topic disagree.
    count : int
        Messages on the topic.
    """

    name: str
    msgtype: str
    count: int

    def describe(self) -> str:
        """``/a (sensor_msgs/msg/Image, 30)``."""
        return f"{self.name} ({self.msgtype}, {self.count})"


# --------------------------------------------------------------------------- decoding


def _where(topic: str | None) -> str:
    return f"topic {topic}: " if topic else ""


def _bytes_of(data: Any) -> NDArray[np.uint8]:
    """The message's ``data`` field as a flat uint8 array (numpy, bytes, array or list)."""
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data).reshape(-1).view(np.uint8)
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except TypeError:
        return np.asarray(data, dtype=np.uint8).reshape(-1)


def _depth_from_metres(depth: NDArray[Any]) -> DepthImage:
    """float32 metres with NaN for no reading (zero, negative or infinite: REP 117)."""
    metres = np.asarray(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        metres = np.where(np.isfinite(metres) & (metres > 0), metres, np.float32(np.nan))
    result: DepthImage = metres.astype(np.float32, copy=False)
    return result


def _depth_from_millimetres(raw: NDArray[Any]) -> DepthImage:
    metres = raw.astype(np.float32) * np.float32(DEPTH_16UC1_SCALE_M)
    metres[raw == 0] = np.nan
    return metres


def image_from_message(msg: ImageMessage, *, topic: str | None = None) -> ColourImage | DepthImage:
    """Decode a ``sensor_msgs/Image`` into a colour or a depth image.

    Parameters
    ----------
    msg : sensor_msgs/Image
        Any object with ``height``, ``width``, ``encoding``, ``is_bigendian``, ``step``
        and ``data`` (bytes, a uint8 array or an ``array.array``). Rows may be padded:
        ``step`` bytes apart, of which ``width`` pixels are read.
    topic : str, optional
        Named in error messages.

    Returns
    -------
    ndarray
        For a colour encoding (:data:`COLOUR_ENCODINGS`): shape ``(H, W, 3)``, uint8,
        RGB (grey is repeated into the three channels, alpha is dropped, 16-bit values
        are scaled to 8 bits; YUV and Bayer are converted by rosbags-image with OpenCV,
        Bayer demosaiced bilinearly). For a depth
        encoding (:data:`DEPTH_ENCODINGS`): shape ``(H, W)``, float32 metres, NaN where
        there is no reading (``16UC1`` 0; ``32FC1`` 0, NaN or infinite).

    Raises
    ------
    SourceError
        An unsupported encoding (the message names the topic and the encoding and lists
        the supported ones), a ``step`` shorter than a row, fewer bytes than
        ``height`` rows, data rosbags-image cannot convert (a YUV 4:2:2 image of odd
        width), or rosbags-image missing for an encoding that needs it.

    References
    ----------
    REP 118 (16UC1 in millimetres, 32FC1 in metres), REP 117 (no-reading values).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> msg = SimpleNamespace(height=1, width=2, encoding="16UC1", is_bigendian=0, step=4,
    ...                       data=bytes([232, 3, 0, 0]))
    >>> image_from_message(msg)
    array([[ 1., nan]], dtype=float32)
    """
    encoding = str(msg.encoding).strip()
    if encoding in _ENCODINGS:
        bytes_per_pixel, element = _ENCODINGS[encoding]
    elif encoding in LIBRARY_ENCODINGS:
        bytes_per_pixel, element = LIBRARY_ENCODINGS[encoding][0], "library"
    else:
        raise SourceError(
            f"{_where(topic)}unsupported image encoding {encoding!r}; supported: {_SUPPORTED_TEXT}"
        )
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = width * bytes_per_pixel
    if height <= 0 or width <= 0:
        raise SourceError(f"{_where(topic)}expected a non-empty image, got {width}x{height}")
    if step < row_bytes:
        raise SourceError(
            f"{_where(topic)}step {step} is shorter than a row of {width} {encoding} pixels "
            f"({row_bytes} bytes)"
        )
    data = _bytes_of(msg.data)
    needed = step * (height - 1) + row_bytes
    if data.size < needed:
        raise SourceError(
            f"{_where(topic)}{encoding} image {width}x{height} with step {step} needs "
            f"{needed} bytes, got {data.size}"
        )
    # Skip the padding at the end of each row; the last row may come unpadded.
    rows = np.lib.stride_tricks.as_strided(
        data, shape=(height, row_bytes), strides=(step, 1), writeable=False
    )
    pixels = np.ascontiguousarray(rows)
    if element == "library":
        return _decode_with_rosbags_image(
            pixels,
            encoding,
            height=height,
            width=width,
            bigendian=bool(msg.is_bigendian),
            topic=topic,
        )
    if element == "u1":
        channels = pixels.reshape(height, width, bytes_per_pixel)
        if encoding == "mono8":
            colour: ColourImage = np.repeat(channels, 3, axis=2)
        elif encoding in ("rgb8", "rgba8"):
            colour = np.ascontiguousarray(channels[:, :, :3])
        else:
            colour = np.ascontiguousarray(channels[:, :, 2::-1])
        return colour
    order = ">" if msg.is_bigendian else "<"
    values = pixels.view(np.dtype(order + element)).reshape(height, width)
    if encoding == "16UC1":
        return _depth_from_millimetres(values)
    return _depth_from_metres(values)


def _decode_with_rosbags_image(
    pixels: NDArray[np.uint8],
    encoding: str,
    *,
    height: int,
    width: int,
    bigendian: bool,
    topic: str | None,
) -> ColourImage:
    """Unpadded rows of a :data:`LIBRARY_ENCODINGS` image as ``(H, W, 3)`` uint8 RGB."""
    try:
        from rosbags.image import ImageError, image_to_cvimage
    except ImportError as err:
        raise SourceError(
            f"{_where(topic)}decoding {encoding!r} images needs rosbags-image: {INSTALL_HINT}"
        ) from err
    if encoding in _YUV422_ENCODINGS and width % 2:
        raise SourceError(
            f"{_where(topic)}{encoding} image: expected an even width (two pixels share "
            f"their colour), got {width}"
        )
    target = LIBRARY_ENCODINGS[encoding][1]
    unpadded = SimpleNamespace(
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=int(bigendian),
        step=pixels.shape[1],
        data=pixels.reshape(-1),
    )
    try:
        decoded = np.asarray(image_to_cvimage(unpadded, target))  # type: ignore[arg-type]
    except (ImageError, cv2.error, ValueError, TypeError) as err:
        text = " ".join(str(err).split()) or type(err).__name__
        raise SourceError(
            f"{_where(topic)}cannot decode {encoding!r} image {width}x{height}: {text}"
        ) from err
    if decoded.dtype != np.uint8:
        decoded = decoded.astype(np.uint8)
    if target == "mono8":
        grey = decoded.reshape(height, width, 1)
        colour: ColourImage = np.repeat(grey, 3, axis=2)
    elif target == "bgr8":
        colour = np.ascontiguousarray(decoded.reshape(height, width, 3)[:, :, ::-1])
    else:
        colour = np.ascontiguousarray(decoded.reshape(height, width, 3))
    return colour


def compressed_image_from_message(
    msg: CompressedImageMessage, *, topic: str | None = None
) -> ColourImage | DepthImage:
    """Decode a ``sensor_msgs/CompressedImage`` (JPEG or PNG) with OpenCV.

    Parameters
    ----------
    msg : sensor_msgs/CompressedImage
        Any object with ``format`` and ``data``. The format is what image_transport
        writes: ``jpeg``, ``png``, ``rgb8; jpeg compressed bgr8``, ``16UC1; png
        compressed``, ``16UC1; compressedDepth png``; when it names neither JPEG nor
        PNG the data's signature decides.
    topic : str, optional
        Named in error messages.

    Returns
    -------
    ndarray
        Colour: shape ``(H, W, 3)``, uint8, RGB (grey images are repeated into three
        channels). Depth, when the format says ``16UC1``, ``mono16`` or
        ``compressedDepth``: a 16-bit PNG in millimetres as shape ``(H, W)`` float32
        metres, NaN where the value is 0.

    Raises
    ------
    SourceError
        Neither JPEG nor PNG, data that does not decode, a depth format whose PNG is not
        16-bit single-channel, a 16-bit image whose format does not say depth, or a
        quantised ``32FC1`` compressedDepth image.

    References
    ----------
    image_transport_plugins: compressed_image_transport, compressed_depth_image_transport.
    """
    fmt = str(msg.format).strip()
    lowered = fmt.lower()
    data = _bytes_of(msg.data)
    head = data[:16].tobytes()
    is_depth = any(word in lowered for word in ("16uc1", "mono16", "compresseddepth", "32fc1"))
    if "compresseddepth" in lowered:
        if "32fc1" in lowered:
            raise SourceError(
                f"{_where(topic)}unsupported compressed format {fmt!r} (quantised 32FC1 "
                f"depth); supported: {_COMPRESSED_TEXT}"
            )
        skipped = data[_COMPRESSED_DEPTH_HEADER_BYTES:]
        if not head.startswith(_PNG_SIGNATURE) and skipped[:8].tobytes() == _PNG_SIGNATURE:
            data = skipped
            head = data[:16].tobytes()
    named = "jpeg" in lowered or "jpg" in lowered or "png" in lowered
    signed = head.startswith(_PNG_SIGNATURE) or head.startswith(_JPEG_SIGNATURE)
    if not (named or signed):
        raise SourceError(
            f"{_where(topic)}unsupported compressed format {fmt!r}; supported: {_COMPRESSED_TEXT}"
        )
    decoded = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if decoded is None:
        raise SourceError(f"{_where(topic)}cannot decode {fmt!r} image data ({data.size} bytes)")
    if is_depth:
        if decoded.dtype != np.uint16 or decoded.ndim != 2:
            raise SourceError(
                f"{_where(topic)}format {fmt!r} says depth: expected a 16-bit single-channel "
                f"image, got {decoded.dtype} with shape {decoded.shape}"
            )
        return _depth_from_millimetres(decoded)
    if decoded.dtype != np.uint8:
        raise SourceError(
            f"{_where(topic)}format {fmt!r}: expected an 8-bit colour image, got "
            f"{decoded.dtype} (a 16-bit depth PNG needs a format like '16UC1; png')"
        )
    if decoded.ndim == 2:
        colour: ColourImage = np.repeat(decoded[:, :, np.newaxis], 3, axis=2)
    elif decoded.shape[2] == 1:
        colour = np.repeat(decoded, 3, axis=2)
    else:
        colour = np.ascontiguousarray(decoded[:, :, 2::-1])  # BGR or BGRA -> RGB
    return colour


def _decode(msgtype: str, msg: Any, topic: str) -> ColourImage | DepthImage:
    if msgtype == COMPRESSED_IMAGE_MSGTYPE:
        return compressed_image_from_message(msg, topic=topic)
    return image_from_message(msg, topic=topic)


# --------------------------------------------------------------------------- bags


def _bag_error(path: Path, err: BaseException) -> SourceError:
    text = " ".join(str(err).split()) or type(err).__name__
    hint = ""
    if path.suffix == ".bag" and "index" in text.lower():
        hint = " (a recording that was cut short may be repaired with `rosbag reindex`)"
    return SourceError(f"{path}: cannot read as a ROS bag: {text}{hint}")


def _guarded(path: Path, items: Iterator[_T]) -> Iterator[_T]:
    """``items``, with whatever rosbags raises on a corrupt file as one SourceError."""
    while True:
        try:
            item = next(items)
        except StopIteration:
            return
        # rosbags raises many kinds on damaged data (ReaderError, struct.error, zstd and
        # lz4 errors, failed asserts); only rosbags code runs inside this try.
        except Exception as err:
            raise _bag_error(path, err) from err
        yield item


def _resolve(path: str | os.PathLike[str]) -> tuple[Path, Path, str]:
    """The given path, what to hand to AnyReader, and the bag format."""
    given = Path(path)
    if not given.exists():
        raise SourceError(f"{given}: no such file or folder")
    expected = "a ROS 1 .bag file, a ROS 2 bag folder (metadata.yaml) or its .db3/.mcap file"
    if given.is_file():
        suffix = given.suffix.lower()
        if given.suffix == ".bag":  # rosbags tells ROS 1 from ROS 2 by this exact suffix
            return given, given, "ROS 1 bag"
        if suffix in (".db3", ".mcap"):
            storage = "sqlite3" if suffix == ".db3" else "mcap"
            folder = given.parent
            bag = folder if (folder / "metadata.yaml").is_file() else given
            return given, bag, f"ROS 2 bag ({storage})"
        raise SourceError(f"{given}: not a ROS bag; expected {expected}")
    try:
        stores = sorted(p for p in given.iterdir() if p.suffix in (".db3", ".mcap"))
    except OSError as err:
        raise SourceError(f"{given}: cannot list folder: {err.strerror or err}") from err
    if (given / "metadata.yaml").is_file():
        storage = "mcap" if any(p.suffix == ".mcap" for p in stores) else "sqlite3"
        return given, given, f"ROS 2 bag ({storage})"
    if len(stores) == 1:
        storage = "sqlite3" if stores[0].suffix == ".db3" else "mcap"
        return given, stores[0], f"ROS 2 bag ({storage})"
    if stores:
        raise SourceError(
            f"{given}: {len(stores)} storage files and no metadata.yaml; pass one .db3/.mcap file"
        )
    raise SourceError(f"{given}: folder holds no metadata.yaml, .db3 or .mcap; expected {expected}")


@contextmanager
def _open_reader(path: Path, bag: Path) -> Iterator[AnyReader]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as err:
        raise SourceError(f"{path}: reading ROS bags needs rosbags: {INSTALL_HINT}") from err
    try:
        # Bags written without message definitions (old ROS 2 sqlite3) use Humble's types.
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as err:  # rosbags: AnyReaderError, or lower-level errors on damage
        raise _bag_error(path, err) from err
    try:
        yield reader
    finally:
        reader.close()


def _topics(path: Path, reader: AnyReader) -> dict[str, TopicInfo]:
    try:
        topics = reader.topics
    except Exception as err:  # rosbags on a damaged index
        raise _bag_error(path, err) from err
    return {
        name: TopicInfo(name, info.msgtype or "mixed", int(info.msgcount))
        for name, info in sorted(topics.items())
    }


def list_topics(path: str | os.PathLike[str]) -> list[TopicInfo]:
    """Every topic of a bag with its message type and count, by name.

    Parameters
    ----------
    path : str or path-like
        A ROS 1 ``.bag`` file, a ROS 2 bag folder, or the ``.db3`` / ``.mcap`` file of
        one.

    Returns
    -------
    list of TopicInfo

    Raises
    ------
    SourceError
        The path is not a bag, the bag is truncated or corrupt, or rosbags is missing.
    """
    given, bag, _ = _resolve(path)
    with _open_reader(given, bag) as reader:
        return list(_topics(given, reader).values())


def image_topics(path: str | os.PathLike[str]) -> list[TopicInfo]:
    """The ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` topics of a bag.

    See :func:`list_topics`.
    """
    return [topic for topic in list_topics(path) if topic.msgtype in _IMAGE_MSGTYPES]


# --------------------------------------------------------------------------- choosing


@dataclass(frozen=True)
class _ImageTopic:
    """An image topic and what its first message decodes to."""

    name: str
    msgtype: str
    encoding: str  # Image encoding or CompressedImage format
    size: tuple[int, int] | None  # (height, width); None when the first message fails
    is_depth: bool | None  # None when the first message fails
    error: str | None  # the decoder's message when the first message fails

    @property
    def compressed(self) -> bool:
        return self.msgtype == COMPRESSED_IMAGE_MSGTYPE

    @property
    def kind(self) -> str | None:
        """``colour``, ``depth`` or None (undecodable, or a colour image named depth)."""
        if self.is_depth is None:
            return None
        if self.is_depth:
            return "depth"
        return None if "depth" in self.name.lower() else "colour"


def _inspect(name: str, msgtype: str, msg: Any) -> _ImageTopic:
    compressed = msgtype == COMPRESSED_IMAGE_MSGTYPE
    encoding = str(msg.format if compressed else msg.encoding).strip()
    try:
        image = _decode(msgtype, msg, name)
    except SourceError as err:
        return _ImageTopic(name, msgtype, encoding, None, None, str(err))
    size = (int(image.shape[0]), int(image.shape[1]))
    return _ImageTopic(name, msgtype, encoding, size, image.ndim == 2, None)


def _colour_rank(topic: _ImageTopic) -> tuple[int, bool, str]:
    lowered = topic.name.lower()
    score = 2 * any(word in lowered for word in ("color", "colour", "rgb"))
    score += "image_raw" in lowered
    return (-score, topic.compressed, topic.name)


def _depth_rank(topic: _ImageTopic, size: tuple[int, int] | None) -> tuple[bool, bool, bool, str]:
    return (topic.size != size, "aligned" not in topic.name.lower(), topic.compressed, topic.name)


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class _Plan:
    """What the scan of the bag found: everything but the pixels."""

    stamps_ns: NDArray[np.int64]  # colour header stamps in frame (stamp) order
    depth_of: tuple[int | None, ...]  # frame index -> header stamp of its depth message
    depth_uses: dict[int, int]  # depth header stamp -> frames that use it
    grippers: tuple[GripperState | None, ...]
    flags: dict[str, NDArray[np.int64]]  # report key -> count per frame
    period_ns: float | None  # median positive stamp difference


def _stamp_ns(msg: Any, bag_ns: int) -> tuple[int, bool]:
    """Header stamp in ns, or the bag's record time when the header is unstamped."""
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 1_000_000_000 + int(getattr(stamp, "nanosec", 0))
    return (ns, True) if ns != 0 else (int(bag_ns), False)


def _nearest(
    stamps_ns: NDArray[np.int64], sorted_ns: NDArray[np.int64], tolerance_ns: float
) -> NDArray[np.int64]:
    """Index into ``sorted_ns`` nearest to each stamp (earlier on ties); -1 if too far."""
    result = np.full(stamps_ns.shape, -1, dtype=np.int64)
    if sorted_ns.size == 0:
        return result
    after = np.searchsorted(sorted_ns, stamps_ns, side="left")
    before = np.clip(after - 1, 0, sorted_ns.size - 1)
    after = np.clip(after, 0, sorted_ns.size - 1)
    d_before = np.abs(stamps_ns - sorted_ns[before])
    d_after = np.abs(sorted_ns[after] - stamps_ns)
    best = np.where(d_after < d_before, after, before)
    distance = np.minimum(d_before, d_after)
    return np.where(distance <= tolerance_ns, best, result)


def _closure_map(
    positions: list[tuple[float, ...]], open_m: float | None, closed_m: float | None
) -> tuple[float, float] | None:
    """``(open_m, closed_m)``: given, or the extremes seen; None when they coincide."""
    values = [value for reading in positions for value in reading]
    if not values:
        return None
    low, high = min(values), max(values)
    if open_m is None and closed_m is None:
        open_m, closed_m = high, low
    elif open_m is None:
        assert closed_m is not None
        open_m = low if abs(low - closed_m) > abs(high - closed_m) else high
    elif closed_m is None:
        closed_m = low if abs(low - open_m) > abs(high - open_m) else high
    if open_m == closed_m:
        return None
    return open_m, closed_m


def _closure(position_m: float, open_m: float, closed_m: float) -> float:
    return float(np.clip((position_m - open_m) / (closed_m - open_m), 0.0, 1.0))


# --------------------------------------------------------------------------- camera info


def camera_info_topic_for(image_topic: str, *, compressed: bool = False) -> str:
    """The ``camera_info`` topic beside an image topic (image_transport's layout).

    Parameters
    ----------
    image_topic : str
        An image topic, e.g. ``/camera/color/image_raw``.
    compressed : bool
        The topic is a transport of a base topic (``/camera/color/image_raw/compressed``):
        its last name is dropped first.

    Returns
    -------
    str

    Examples
    --------
    >>> camera_info_topic_for("/camera/color/image_raw")
    '/camera/color/camera_info'
    >>> camera_info_topic_for("/camera/color/image_raw/compressed", compressed=True)
    '/camera/color/camera_info'
    """
    base = image_topic.rstrip("/")
    if compressed and base.count("/") > 1:
        base = base.rsplit("/", 1)[0]
    namespace = base.rsplit("/", 1)[0]
    return f"{namespace}/camera_info"


def _matrix(msg: Any, name: str) -> NDArray[np.float64]:
    """``k`` / ``p`` of a ROS 2 CameraInfo, ``K`` / ``P`` of a ROS 1 one."""
    values = getattr(msg, name, None)
    if values is None:
        values = getattr(msg, name.upper(), ())
    return np.asarray(values, dtype=np.float64).reshape(-1)


def intrinsics_from_camera_info(
    msg: Any, *, size: tuple[int, int], rectified: bool = False
) -> tuple[Intrinsics | None, str | None]:
    """Pinhole intrinsics of a ``sensor_msgs/CameraInfo``, checked against the images.

    Parameters
    ----------
    msg : sensor_msgs/CameraInfo
        Any object with ``width``, ``height`` and ``k`` and ``p`` (ROS 2) or ``K`` and
        ``P`` (ROS 1), row-major.
    size : (int, int)
        ``(height, width)`` of the images the intrinsics are for, pixels.
    rectified : bool
        The images are rectified: fx, fy, cx, cy come from the projection ``P``
        instead of the camera matrix ``K``.

    Returns
    -------
    intrinsics : Intrinsics or None
        None when they cannot be used.
    problem : str or None
        Why not: a size other than ``size``, or a zero matrix (uncalibrated).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> msg = SimpleNamespace(width=640, height=480, k=[600, 0, 320, 0, 601, 240, 0, 0, 1],
    ...                       p=[0.0] * 12)
    >>> intrinsics_from_camera_info(msg, size=(480, 640))[0]
    Intrinsics(width=640, height=480, fx=600.0, fy=601.0, cx=320.0, cy=240.0)
    >>> intrinsics_from_camera_info(msg, size=(240, 320))[1]
    'CameraInfo is 640x480 but the images are 320x240'
    """
    width, height = int(msg.width), int(msg.height)
    if (height, width) != tuple(size):
        return None, f"CameraInfo is {width}x{height} but the images are {size[1]}x{size[0]}"
    name, rows = ("p", 4) if rectified else ("k", 3)
    values = _matrix(msg, name)
    if values.size != 3 * rows:
        return None, f"CameraInfo {name.upper()} has {values.size} values, expected {3 * rows}"
    matrix = values.reshape(3, rows)
    fx, fy, cx, cy = matrix[0, 0], matrix[1, 1], matrix[0, 2], matrix[1, 2]
    if not (np.isfinite(matrix).all() and fx > 0 and fy > 0):
        return None, (
            f"CameraInfo {name.upper()} has no focal length (fx {fx:g}, fy {fy:g}): "
            "the camera is not calibrated"
        )
    return Intrinsics(width, height, float(fx), float(fy), float(cx), float(cy)), None


# --------------------------------------------------------------------------- source


class RosbagSource:
    """Colour (and depth, and gripper) frames of a ROS 1 or ROS 2 bag.

    The bag is scanned once when the source is made (header stamps, image sizes,
    gripper readings: no pixels are kept), so :attr:`info` is complete before the first
    frame; images are decoded one at a time while iterating. Iterating again starts
    from the first frame.

    Parameters
    ----------
    path : str or path-like
        A ROS 1 ``.bag`` file, a ROS 2 bag folder (``metadata.yaml`` with ``.db3`` or
        ``.mcap`` storage), or the ``.db3`` / ``.mcap`` file of one (its folder is read
        when it holds ``metadata.yaml``).
    rgb_topic : str, optional
        ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` colour topic; by default
        chosen as the module documentation says.
    depth_topic : str, optional
        ``sensor_msgs/Image`` (``16UC1`` millimetres, ``32FC1`` metres) or a 16-bit PNG
        ``CompressedImage``, the size of the colour images (an aligned depth topic); by
        default chosen as the module documentation says; ``""`` for none.
    gripper_topic : str, optional
        ``sensor_msgs/JointState`` of the gripper: the first position is the left
        finger, the second the right one (one position drives both). None: no gripper.
    camera_info_topic : str, optional
        ``sensor_msgs/CameraInfo`` of the colour camera, for ``info.intrinsics``; by
        default the ``camera_info`` topic beside the colour topic, when the bag has one
        (see the module documentation); ``""`` for none.
    tolerance_s : float
        Colour and depth (and gripper) messages pair when their header stamps are at
        most this far apart, seconds.
    fps : float, optional
        Nominal frame rate; by default 1 / the median difference of consecutive colour
        stamps.
    gripper_open_m, gripper_closed_m : float, optional
        Joint positions of the open (closure 0) and closed (closure 1) gripper, in the
        joint's unit (metres for a prismatic joint, radians for a revolute one);
        closure ``(position - open) / (closed - open)``, clipped to ``[0, 1]``, so
        either direction works. By default the largest position seen in the bag is
        open and the smallest closed (joints that measure the opening, as Franka's
        finger joints in metres); a gripper whose position grows as it closes (Robotiq's
        ``finger_joint``) needs at least one of them, or its closure reads inverted.
        When only one is given, the other is the position seen farthest from it. When
        the two coincide (a gripper that never moved), frames get no gripper state and
        ``info.extra["gripper_note"]`` says so.

    Attributes
    ----------
    info : SourceInfo
        ``fps``, ``frames`` (colour messages), ``width``, ``height``, ``has_depth``,
        ``intrinsics`` (from CameraInfo, or None); ``extra`` holds the bag format, the
        chosen topics, ``start_stamp_ns`` (the header stamp of frame 0, ns), notes on
        the gripper and the camera info when they could not be used, every topic (name,
        msgtype, count) and ``counts``: the totals :attr:`report` reaches after a full
        pass.
    report : dict of str to int
        Counts over the frames yielded so far, reset when iteration starts:
        ``frames``; ``duplicate_stamps`` (a colour stamp equal to the one before);
        ``unordered_stamps`` (a colour message whose header stamp is earlier than that
        of the colour message recorded just before it: the bag is read in record
        order, and frames are still yielded in stamp order); ``gaps`` (consecutive
        stamps more than 1.5 median periods apart) and ``dropped_frames`` (the periods
        missing in them); ``colour_without_depth`` and ``colour_without_gripper``
        (frames with no message within ``tolerance_s``; only with such a topic);
        ``unstamped`` (colour messages with a zero header stamp, placed at their record
        time).

    Raises
    ------
    SourceError
        The path is not a bag; a truncated or corrupt bag (one line); a topic that is
        not in the bag (the message lists the topics, types and counts) or has the
        wrong type; no colour topic found; an unsupported encoding; depth of another
        size than colour; no frame rate from a single frame without ``fps``; rosbags
        missing; a named ``camera_info_topic`` that is not CameraInfo, holds no
        message, or does not fit the colour images. While iterating: a message that
        does not decode, or changes size.
    InputError
        ``tolerance_s`` or ``fps`` not positive, ``gripper_open_m == gripper_closed_m``,
        or the same topic for colour and depth.

    Examples
    --------
    >>> source = RosbagSource("grasp.bag", gripper_topic="/gripper/joint_states")  # doctest: +SKIP
    >>> for frame in source:  # doctest: +SKIP
    ...     print(frame.index, frame.stamp_s, frame.depth is not None)
    >>> source.report  # doctest: +SKIP
    {'frames': 300, 'duplicate_stamps': 0, 'unordered_stamps': 0, 'gaps': 1, ...}
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        rgb_topic: str | None = None,
        depth_topic: str | None = None,
        gripper_topic: str | None = None,
        camera_info_topic: str | None = None,
        tolerance_s: float = 0.02,
        fps: float | None = None,
        gripper_open_m: float | None = None,
        gripper_closed_m: float | None = None,
    ) -> None:
        if not (math.isfinite(tolerance_s) and tolerance_s > 0):
            raise InputError(f"tolerance_s: expected a positive number, got {tolerance_s}")
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps: expected a positive number, got {fps}")
        for name, value in (
            ("gripper_open_m", gripper_open_m),
            ("gripper_closed_m", gripper_closed_m),
        ):
            if value is not None and not math.isfinite(value):
                raise InputError(f"{name}: expected a finite number, got {value}")
        if gripper_open_m is not None and gripper_open_m == gripper_closed_m:
            raise InputError(
                f"gripper_open_m and gripper_closed_m: expected different positions, "
                f"got {gripper_open_m} for both"
            )
        if rgb_topic is not None and rgb_topic == depth_topic:
            raise InputError(f"rgb_topic and depth_topic: expected two topics, got {rgb_topic}")
        self._path, self._bag, bag_format = _resolve(path)
        self._tolerance_ns = tolerance_s * 1e9
        with _open_reader(self._path, self._bag) as reader:
            topics = _topics(self._path, reader)
            for topic in (rgb_topic, depth_topic or None, gripper_topic, camera_info_topic or None):
                if topic is not None and topic not in topics:
                    listing = ", ".join(t.describe() for t in topics.values()) or "none"
                    raise SourceError(f"topic {topic} not in {self._path}; topics: {listing}")
            colour, depth = self._choose(reader, topics, rgb_topic, depth_topic)
            self._colour = colour
            self._depth = depth
            self._gripper_topic = gripper_topic
            if gripper_topic is not None:
                self._check_type(topics[gripper_topic], (JOINT_STATE_MSGTYPE,), "gripper_topic")
            intrinsics, camera_info = self._camera_info(reader, topics, camera_info_topic)
            plan, note = self._scan(reader, gripper_open_m, gripper_closed_m)
        self._plan = plan
        if fps is None:
            if plan.period_ns is None:
                raise SourceError(
                    f"{self._path}: cannot tell the frame rate from {plan.stamps_ns.size} "
                    f"colour frame(s) on {colour.name} with distinct stamps; pass fps="
                )
            fps = 1e9 / plan.period_ns
        self.report: dict[str, int] = {key: 0 for key in plan.flags}
        counts = {key: int(values.sum()) for key, values in plan.flags.items()}
        extra: dict[str, Any] = {
            "bag_format": bag_format,
            "rgb_topic": f"{colour.name} ({colour.encoding})",
            "depth_topic": f"{depth.name} ({depth.encoding})" if depth else "none",
        }
        extra.update(camera_info)
        if gripper_topic is not None:
            extra["gripper_topic"] = gripper_topic
        if note:
            extra["gripper_note"] = note
        if plan.stamps_ns.size:
            extra["start_stamp_ns"] = int(plan.stamps_ns[0])
        extra["counts"] = counts
        extra["topics"] = [
            {"name": t.name, "msgtype": t.msgtype, "count": t.count} for t in topics.values()
        ]
        assert colour.size is not None
        self.info = SourceInfo(
            path=self._path,
            fps=float(fps),
            frames=int(plan.stamps_ns.size),
            width=colour.size[1],
            height=colour.size[0],
            has_depth=depth is not None,
            intrinsics=intrinsics,
            extra=extra,
        )

    # ------------------------------------------------------------------ construction

    def _check_type(self, topic: TopicInfo, msgtypes: tuple[str, ...], what: str) -> None:
        if topic.msgtype not in msgtypes:
            raise SourceError(
                f"{self._path}: {what} {topic.name}: expected {' or '.join(msgtypes)}, "
                f"got {topic.msgtype}"
            )

    def _first_messages(self, reader: AnyReader, names: list[str]) -> dict[str, tuple[str, Any]]:
        """The first message of each topic, deserialised, with its type."""
        firsts: dict[str, tuple[str, Any]] = {}
        connections = reader.connections
        for name in names:
            conns = [c for c in connections if c.topic == name]
            messages = reader.messages(connections=conns)
            try:
                for conn, _, raw in _guarded(self._path, messages):
                    firsts[name] = (conn.msgtype, self._deserialize(reader, conn, raw))
                    break
            finally:
                messages.close()
        return firsts

    def _deserialize(self, reader: AnyReader, conn: Connection, raw: bytes) -> Any:
        try:
            return reader.deserialize(raw, conn.msgtype)
        except Exception as err:  # rosbags on a damaged message
            raise _bag_error(self._path, err) from err

    def _choose(
        self,
        reader: AnyReader,
        topics: dict[str, TopicInfo],
        rgb_topic: str | None,
        depth_topic: str | None,
    ) -> tuple[_ImageTopic, _ImageTopic | None]:
        if rgb_topic is not None:
            self._check_type(topics[rgb_topic], _IMAGE_MSGTYPES, "rgb_topic")
        if depth_topic:
            self._check_type(topics[depth_topic], _IMAGE_MSGTYPES, "depth_topic")
        wanted = [rgb_topic] if rgb_topic is not None else []
        if depth_topic:
            wanted.append(depth_topic)
        if rgb_topic is None or depth_topic is None:
            wanted += [t.name for t in topics.values() if t.msgtype in _IMAGE_MSGTYPES]
        names = list(dict.fromkeys(n for n in wanted if topics[n].count > 0))
        inspected = {
            name: _inspect(name, msgtype, msg)
            for name, (msgtype, msg) in self._first_messages(reader, names).items()
        }
        if rgb_topic is not None:
            if topics[rgb_topic].count == 0:
                raise SourceError(f"{self._path}: rgb_topic {rgb_topic} holds no messages")
            colour = self._explicit(inspected[rgb_topic], "colour", "rgb_topic")
        else:
            colours = sorted(
                (t for t in inspected.values() if t.kind == "colour" and t.name != depth_topic),
                key=_colour_rank,
            )
            if not colours:
                listing = ", ".join(t.describe() for t in topics.values()) or "none"
                raise SourceError(
                    f"{self._path}: no colour image topic (sensor_msgs/Image with encoding "
                    f"{', '.join(COLOUR_ENCODINGS)}, or CompressedImage); topics: {listing}"
                )
            colour = colours[0]
        depth: _ImageTopic | None = None
        if depth_topic:
            if topics[depth_topic].count == 0:
                raise SourceError(f"{self._path}: depth_topic {depth_topic} holds no messages")
            depth = self._explicit(inspected[depth_topic], "depth", "depth_topic")
        elif depth_topic is None:
            depths = sorted(
                (t for t in inspected.values() if t.kind == "depth" and t.name != colour.name),
                key=lambda t: _depth_rank(t, colour.size),
            )
            depth = depths[0] if depths else None
        if depth is not None and depth.size != colour.size:
            assert depth.size is not None and colour.size is not None
            raise SourceError(
                f"{self._path}: depth topic {depth.name} is {depth.size[1]}x{depth.size[0]} "
                f"but colour topic {colour.name} is {colour.size[1]}x{colour.size[0]}; "
                "a frame needs both the same size (pick an aligned depth topic with "
                "depth_topic=, or depth_topic='' for colour only)"
            )
        return colour, depth

    def _explicit(self, topic: _ImageTopic, kind: str, what: str) -> _ImageTopic:
        """Check that a topic the caller named holds the kind of image asked for."""
        if topic.error is not None:
            raise SourceError(f"{self._path}: {topic.error}")
        if kind == "depth" and not topic.is_depth:
            raise SourceError(
                f"{self._path}: {what} {topic.name}: {topic.encoding!r} is not depth; "
                f"expected {' or '.join(DEPTH_ENCODINGS)} or a 16-bit PNG CompressedImage"
            )
        if kind == "colour" and topic.is_depth:
            raise SourceError(
                f"{self._path}: {what} {topic.name}: {topic.encoding!r} is depth; "
                f"expected a colour encoding ({', '.join(COLOUR_ENCODINGS)}) or JPEG/PNG"
            )
        return topic

    def _camera_info(
        self, reader: AnyReader, topics: dict[str, TopicInfo], named: str | None
    ) -> tuple[Intrinsics | None, dict[str, str]]:
        """The colour camera's intrinsics and what to say of them in ``info.extra``."""
        colour = self._colour
        if named == "":
            return None, {}
        if named is not None:
            self._check_type(topics[named], (CAMERA_INFO_MSGTYPE,), "camera_info_topic")
            if topics[named].count == 0:
                raise SourceError(f"{self._path}: camera_info_topic {named} holds no messages")
            name = named
        else:
            name = camera_info_topic_for(colour.name, compressed=colour.compressed)
            found = topics.get(name)
            if found is None or found.msgtype != CAMERA_INFO_MSGTYPE or found.count == 0:
                others = [t.name for t in topics.values() if t.msgtype == CAMERA_INFO_MSGTYPE]
                if not others:
                    return None, {}
                return None, {
                    "camera_info_note": (
                        f"no CameraInfo at {name} beside {colour.name}; CameraInfo topics: "
                        f"{', '.join(others)} (pick one with camera_info_topic=)"
                    )
                }
        _, msg = self._first_messages(reader, [name])[name]
        assert colour.size is not None
        rectified = "rect" in colour.name.lower()
        intrinsics, problem = intrinsics_from_camera_info(
            msg, size=colour.size, rectified=rectified
        )
        if problem is not None:
            if named is not None:
                raise SourceError(f"{self._path}: camera_info_topic {name}: {problem}")
            return None, {"camera_info_note": f"{name} not used: {problem}"}
        matrix = "P" if rectified else "K"
        distortion = _matrix(msg, "d")
        if not rectified and distortion.size and np.any(distortion != 0):
            model = str(getattr(msg, "distortion_model", "") or "unnamed")
            matrix += f"; {model} distortion not applied"
        return intrinsics, {"camera_info_topic": f"{name} ({matrix})"}

    def _scan(
        self, reader: AnyReader, open_m: float | None, closed_m: float | None
    ) -> tuple[_Plan, str | None]:
        colour, depth, gripper = self._colour, self._depth, self._gripper_topic
        names = (
            {colour.name} | ({depth.name} if depth else set()) | ({gripper} if gripper else set())
        )
        conns = [c for c in reader.connections if c.topic in names]
        colour_ns: list[int] = []
        depth_ns: list[int] = []
        gripper_ns: list[int] = []
        positions: list[tuple[float, ...]] = []
        unstamped: list[bool] = []
        gripper_messages = 0
        for conn, bag_ns, raw in _guarded(self._path, iter(reader.messages(connections=conns))):
            msg = self._deserialize(reader, conn, raw)
            stamp, stamped = _stamp_ns(msg, bag_ns)
            if conn.topic == colour.name:
                colour_ns.append(stamp)
                unstamped.append(not stamped)
            elif depth is not None and conn.topic == depth.name:
                depth_ns.append(stamp)
            else:
                gripper_messages += 1
                reading = tuple(float(p) for p in np.asarray(msg.position).reshape(-1)[:2])
                if reading and all(math.isfinite(p) for p in reading):
                    gripper_ns.append(stamp)
                    positions.append(reading)

        read = np.asarray(colour_ns, dtype=np.int64)
        order = np.argsort(read, kind="stable")
        stamps = read[order]
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        frames = stamps.size
        diffs = np.diff(stamps)
        positive = diffs[diffs > 0]
        period = float(np.median(positive)) if positive.size else None

        flags: dict[str, NDArray[np.int64]] = {"frames": np.ones(frames, dtype=np.int64)}
        duplicate = np.zeros(frames, dtype=np.int64)
        duplicate[1:] = diffs == 0
        flags["duplicate_stamps"] = duplicate
        unordered = np.zeros(frames, dtype=np.int64)
        backwards = np.flatnonzero(np.diff(read) < 0) + 1  # in bag order
        unordered[rank[backwards]] = 1
        flags["unordered_stamps"] = unordered
        gaps = np.zeros(frames, dtype=np.int64)
        dropped = np.zeros(frames, dtype=np.int64)
        if period is not None:
            long = np.flatnonzero(diffs > GAP_FACTOR * period) + 1
            gaps[long] = 1
            dropped[long] = np.maximum(np.rint(diffs[long - 1] / period).astype(np.int64) - 1, 1)
        flags["gaps"] = gaps
        flags["dropped_frames"] = dropped

        depth_of: list[int | None] = [None] * frames
        depth_uses: Counter[int] = Counter()
        if depth is not None:
            depth_read = np.asarray(depth_ns, dtype=np.int64)
            depth_order = np.argsort(depth_read, kind="stable")
            nearest = _nearest(stamps, depth_read[depth_order], self._tolerance_ns)
            for frame, index in enumerate(nearest):
                if index >= 0:
                    depth_stamp = int(depth_read[depth_order[index]])
                    depth_of[frame] = depth_stamp
                    depth_uses[depth_stamp] += 1
            flags["colour_without_depth"] = (nearest < 0).astype(np.int64)

        grippers: list[GripperState | None] = [None] * frames
        note: str | None = None
        if gripper is not None:
            mapping = _closure_map(positions, open_m, closed_m)
            if not positions:
                note = (
                    f"no messages on {gripper}"
                    if gripper_messages == 0
                    else f"none of the {gripper_messages} messages on {gripper} holds a "
                    "finite joint position"
                )
            elif mapping is None:
                note = (
                    f"positions constant at {positions[0][0]:g} on {gripper}: closure unknown "
                    "(give the open and closed positions: gripper_open_m and "
                    "gripper_closed_m, --gripper-open and --gripper-closed)"
                )
            grip_read = np.asarray(gripper_ns, dtype=np.int64)
            grip_order = np.argsort(grip_read, kind="stable")
            nearest = _nearest(stamps, grip_read[grip_order], self._tolerance_ns)
            for frame, index in enumerate(nearest):
                if index >= 0 and mapping is not None:
                    reading = positions[int(grip_order[index])]
                    left = _closure(reading[0], *mapping)
                    right = _closure(reading[-1], *mapping)
                    grippers[frame] = GripperState(left_closure=left, right_closure=right)
            flags["colour_without_gripper"] = np.asarray(
                [state is None for state in grippers], dtype=np.int64
            )
            if note is None and frames and all(state is None for state in grippers):
                note = (
                    f"no reading on {gripper} within {self._tolerance_ns / 1e9:g} s of a "
                    "colour stamp (a wider pair tolerance may pair them)"
                )
        unstamped_flags = np.zeros(frames, dtype=np.int64)
        unstamped_flags[rank[np.asarray(unstamped, dtype=bool)]] = 1
        flags["unstamped"] = unstamped_flags
        return (
            _Plan(
                stamps_ns=stamps,
                depth_of=tuple(depth_of),
                depth_uses=dict(depth_uses),
                grippers=tuple(grippers),
                flags=flags,
                period_ns=period,
            ),
            note,
        )

    # ------------------------------------------------------------------ reading

    @property
    def path(self) -> Path:
        """The bag as given."""
        return self._path

    @property
    def stamps_ns(self) -> NDArray[np.int64]:
        """Header stamp of each frame, ns on the header's clock (usually since the Unix
        epoch), in frame order; ``frame.stamp_s`` is the same time from frame 0."""
        stamps: NDArray[np.int64] = self._plan.stamps_ns.copy()
        return stamps

    def _image(self, topic: _ImageTopic, msgtype: str, msg: Any, number: int) -> NDArray[Any]:
        try:
            image = _decode(msgtype, msg, topic.name)
        except SourceError as err:
            raise SourceError(f"{self._path}: message {number}: {err}") from err
        expected = "depth" if topic is self._depth else "colour"
        if (image.ndim == 2) != (expected == "depth"):
            raise SourceError(
                f"{self._path}: topic {topic.name}: message {number}: expected {expected}, "
                f"got a {'depth' if image.ndim == 2 else 'colour'} image"
            )
        size = (self.info.height, self.info.width)
        if (image.shape[0], image.shape[1]) != size:
            raise SourceError(
                f"{self._path}: topic {topic.name}: message {number}: expected "
                f"{size[1]}x{size[0]} like the first colour frame, got "
                f"{image.shape[1]}x{image.shape[0]}"
            )
        return image

    def __iter__(self) -> Iterator[Frame]:
        plan = self._plan
        colour, depth = self._colour, self._depth
        self.report = {key: 0 for key in plan.flags}
        first_ns = int(plan.stamps_ns[0]) if plan.stamps_ns.size else 0
        frames = int(plan.stamps_ns.size)
        uses = dict(plan.depth_uses)
        colours: dict[int, ColourImage] = {}  # frame index -> decoded, waiting for its turn
        depths: dict[int, DepthImage] = {}  # depth stamp -> decoded, still needed
        taken: Counter[int] = Counter()  # colour stamp -> frames of that stamp seen
        colour_read = depth_read = 0
        next_frame = 0
        names = {colour.name} | ({depth.name} if depth else set())
        with _open_reader(self._path, self._bag) as reader:
            conns = [c for c in reader.connections if c.topic in names]
            messages = _guarded(self._path, iter(reader.messages(connections=conns)))
            for conn, bag_ns, raw in messages:
                msg = self._deserialize(reader, conn, raw)
                stamp, _ = _stamp_ns(msg, bag_ns)
                if conn.topic == colour.name:
                    # Frames are in stamp order; equal stamps keep their bag order.
                    slot = int(np.searchsorted(plan.stamps_ns, stamp)) + taken[stamp]
                    taken[stamp] += 1
                    if slot >= frames or int(plan.stamps_ns[slot]) != stamp:
                        raise SourceError(
                            f"{self._path}: topic {colour.name}: message {colour_read} was "
                            "not there when the bag was opened; the bag changed"
                        )
                    colours[slot] = self._image(colour, conn.msgtype, msg, colour_read)
                    colour_read += 1
                elif depth is not None:
                    if uses.get(stamp, 0) > 0 and stamp not in depths:
                        depths[stamp] = self._image(depth, conn.msgtype, msg, depth_read)
                    depth_read += 1
                while next_frame in colours:
                    wanted = plan.depth_of[next_frame]
                    if wanted is not None and wanted not in depths:
                        break
                    yield self._frame(next_frame, colours.pop(next_frame), depths, uses, first_ns)
                    next_frame += 1
        if next_frame < frames:
            raise SourceError(
                f"{self._path}: yielded {next_frame} of {frames} frames; the bag changed "
                "since it was opened"
            )

    def _frame(
        self,
        index: int,
        colour: ColourImage,
        depths: dict[int, DepthImage],
        uses: dict[int, int],
        first_ns: int,
    ) -> Frame:
        plan = self._plan
        wanted = plan.depth_of[index]
        depth: DepthImage | None = None
        if wanted is not None:
            depth = depths[wanted]
            uses[wanted] -= 1
            if uses[wanted] == 0:
                del depths[wanted]
        for key, values in plan.flags.items():
            self.report[key] += int(values[index])
        return Frame(
            colour=colour,
            depth=depth,
            stamp_s=(int(plan.stamps_ns[index]) - first_ns) / 1e9,
            index=index,
            gripper=plan.grippers[index],
        )

    def __repr__(self) -> str:
        return f"RosbagSource({str(self._path)!r}, rgb_topic={self._colour.name!r})"
