//! USB bandwidth check before streaming. A UVC camera streams through an
//! isochronous endpoint whose bandwidth the host controller reserves at
//! VIDIOC_STREAMON; when the cameras sharing one USB bus ask for more than
//! it can reserve, STREAMON fails with ENOSPC ("No space left on device"),
//! the well-known failure of several webcams on one hub. So before any
//! stream starts, every camera is placed on its bus (sysfs:
//! `/sys/class/video4linux/videoN/device` resolved up to the `usbN` root
//! hub and the controller above it), its load estimated from its declared
//! format, and an overloaded bus is warned about by name, with its cameras.
//!
//! The model ([`UsbModel`]): YUYV needs width x height x 2 bytes x fps; an
//! MJPEG stream that divided by a compression ratio (default 6, typical of
//! UVC webcams at their default quality; the driver may reserve more, as it
//! reserves what the camera declares as its largest payload). A bus
//! reserves at most `usable_fraction` (default 0.8: USB 2.0 section 5.6.4
//! allots periodic transfers 80 % of each microframe) of its signalling
//! rate (480 Mbit/s high speed, read from sysfs `speed`).

use super::format::PixelFormat;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The bandwidth model (`[usb]` of the rig file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UsbModel {
    /// YUYV bytes over MJPEG bytes for the same frames (default 6).
    pub mjpeg_compression: f64,
    /// Fraction of a bus's signalling rate it can reserve for isochronous
    /// streams (default 0.8).
    pub usable_fraction: f64,
    /// Signalling rate assumed where sysfs does not tell, Mbit/s (default
    /// 480, USB 2.0 high speed: most webcams, even on USB 3 ports).
    pub default_speed_mbps: f64,
}

impl Default for UsbModel {
    fn default() -> Self {
        Self {
            mjpeg_compression: 6.0,
            usable_fraction: 0.8,
            default_speed_mbps: 480.0,
        }
    }
}

impl UsbModel {
    /// Check the values; `Err` is (key, problem).
    pub fn validate(&self) -> Result<(), (String, String)> {
        if !(self.mjpeg_compression.is_finite() && self.mjpeg_compression >= 1.0) {
            return Err((
                "mjpeg_compression".into(),
                format!(
                    "must be a ratio of at least 1, found {}",
                    self.mjpeg_compression
                ),
            ));
        }
        if !(self.usable_fraction > 0.0 && self.usable_fraction <= 1.0) {
            return Err((
                "usable_fraction".into(),
                format!(
                    "must be above 0 and at most 1, found {}",
                    self.usable_fraction
                ),
            ));
        }
        if !(self.default_speed_mbps.is_finite() && self.default_speed_mbps > 0.0) {
            return Err((
                "default_speed_mbps".into(),
                format!("must be a positive rate, found {}", self.default_speed_mbps),
            ));
        }
        Ok(())
    }

    /// Estimated stream rate of one camera, Mbit/s.
    pub fn camera_mbps(&self, format: PixelFormat, width: u32, height: u32, fps: f64) -> f64 {
        let yuyv = width as f64 * height as f64 * 2.0 * 8.0 * fps / 1e6;
        match format {
            PixelFormat::Yuyv => yuyv,
            PixelFormat::Mjpeg => yuyv / self.mjpeg_compression,
        }
    }
}

/// Where a camera is on the USB tree.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct UsbBus {
    /// The root hub (`usb1`): bandwidth is reserved per bus.
    pub bus: String,
    /// The host controller above it (a PCI address such as
    /// `0000:00:14.0`), when there is one.
    pub controller: Option<String>,
}

/// The bus of a resolved sysfs device path such as
/// `/sys/devices/pci0000:00/0000:00:14.0/usb1/1-2/1-2:1.0`: the `usbN`
/// component and the one before it (the controller). `None` when the
/// device is not on USB.
pub fn bus_of_sysfs_path(path: &Path) -> Option<UsbBus> {
    let parts: Vec<String> = path
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let i = parts.iter().position(|p| {
        p.strip_prefix("usb")
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
    })?;
    let controller = i
        .checked_sub(1)
        .map(|j| parts[j].clone())
        .filter(|c| c != "devices" && c != "/" && !c.is_empty());
    Some(UsbBus {
        bus: parts[i].clone(),
        controller,
    })
}

/// The controller of a udev `/dev/v4l/by-path/` name such as
/// `pci-0000:00:14.0-usb-0:1.4:1.0-video-index0`, for planning a rig whose
/// cameras are not plugged in: the bus is then named after the controller.
pub fn bus_of_by_path_name(device: &Path) -> Option<UsbBus> {
    let name = device.file_name()?.to_str()?;
    let rest = name.strip_prefix("pci-")?;
    let (controller, tail) = rest.split_once("-usb")?;
    if controller.is_empty() || !tail.starts_with('-') && !tail.starts_with("v2-") {
        return None;
    }
    Some(UsbBus {
        bus: format!("pci-{controller}"),
        controller: Some(controller.to_string()),
    })
}

/// Where a V4L2 device is, from sysfs (without opening it): its bus and
/// the signalling rate of its USB device (sysfs `speed`, Mbit/s).
pub fn locate(device: &Path) -> Result<(UsbBus, Option<f64>), String> {
    let dev = std::fs::canonicalize(device).map_err(|e| format!("{}: {e}", device.display()))?;
    let node = dev
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| format!("{}: not a device node", dev.display()))?;
    let sys = PathBuf::from("/sys/class/video4linux")
        .join(&node)
        .join("device");
    let resolved = std::fs::canonicalize(&sys).map_err(|e| format!("{}: {e}", sys.display()))?;
    let bus = bus_of_sysfs_path(&resolved).ok_or_else(|| {
        format!(
            "{} ({}) is not a USB device",
            device.display(),
            resolved.display()
        )
    })?;
    // The interface's parent is the USB device, which knows its speed.
    let speed = resolved
        .ancestors()
        .take(3)
        .find_map(|p| std::fs::read_to_string(p.join("speed")).ok())
        .and_then(|s| s.trim().parse::<f64>().ok());
    Ok((bus, speed))
}

/// One camera for the check.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPlacement {
    /// Camera name.
    pub name: String,
    /// Its bus, `None` when unknown (device absent, not USB).
    pub bus: Option<UsbBus>,
    /// Its USB signalling rate, Mbit/s, when known.
    pub speed_mbps: Option<f64>,
    /// Its estimated stream rate, Mbit/s.
    pub mbps: f64,
}

/// The estimated load of one bus.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoad {
    /// The bus, `None` for the cameras whose bus is unknown.
    pub bus: Option<UsbBus>,
    /// Its cameras, in rig order.
    pub cameras: Vec<String>,
    /// Their estimated rates added, Mbit/s.
    pub mbps: f64,
    /// What the bus can reserve, Mbit/s (unknown bus: not checked, 0).
    pub capacity_mbps: f64,
}

impl BusLoad {
    /// Whether the bus is asked for more than it can reserve.
    pub fn overloaded(&self) -> bool {
        self.bus.is_some() && self.mbps > self.capacity_mbps
    }

    /// A warning naming the bus and its cameras when overloaded.
    pub fn warning(&self) -> Option<String> {
        let bus = self.bus.as_ref().filter(|_| self.overloaded())?;
        Some(format!(
            "USB bus {}{}: cameras {} need about {:.0} Mbit/s, more than the {:.0} Mbit/s it can reserve for video; \
             VIDIOC_STREAMON will likely fail with ENOSPC (No space left on device). \
             Move cameras to another USB controller, use MJPEG, or lower their resolution or frame rate",
            bus.bus,
            bus.controller
                .as_ref()
                .map(|c| format!(" (controller {c})"))
                .unwrap_or_default(),
            self.cameras.join(", "),
            self.mbps,
            self.capacity_mbps
        ))
    }
}

/// Group cameras by bus and add up their loads; buses in name order, the
/// cameras of unknown bus last.
pub fn bus_loads(cameras: &[CameraPlacement], model: &UsbModel) -> Vec<BusLoad> {
    let mut by_bus: BTreeMap<Option<UsbBus>, BusLoad> = BTreeMap::new();
    for c in cameras {
        let load = by_bus.entry(c.bus.clone()).or_insert_with(|| BusLoad {
            bus: c.bus.clone(),
            cameras: Vec::new(),
            mbps: 0.0,
            capacity_mbps: 0.0,
        });
        load.cameras.push(c.name.clone());
        load.mbps += c.mbps;
        if c.bus.is_some() {
            let speed = c.speed_mbps.unwrap_or(model.default_speed_mbps);
            // Cameras of one bus may differ (a full-speed one on a high-
            // speed hub): the bus reserves against the fastest signalling.
            load.capacity_mbps = load.capacity_mbps.max(speed * model.usable_fraction);
        }
    }
    let mut out: Vec<BusLoad> = by_bus.into_values().collect();
    // BTreeMap orders None first: put the unknown bus last.
    if out.first().is_some_and(|b| b.bus.is_none()) {
        let unknown = out.remove(0);
        out.push(unknown);
    }
    out
}

/// The message for a VIDIOC_STREAMON that failed with ENOSPC, in those
/// words, with the bus's estimate when known.
pub fn enospc_message(camera: &str, load: Option<&BusLoad>) -> String {
    let mut m = format!(
        "camera {camera}: VIDIOC_STREAMON failed with ENOSPC (No space left on device): \
         the USB bus cannot reserve the bandwidth this stream asks for"
    );
    if let Some(l) = load
        && let Some(bus) = &l.bus
    {
        m.push_str(&format!(
            "; bus {} carries {} (about {:.0} of {:.0} Mbit/s estimated)",
            bus.bus,
            l.cameras.join(", "),
            l.mbps,
            l.capacity_mbps
        ));
    }
    m.push_str(
        "; move cameras to another USB controller, use MJPEG, or lower resolution or frame rate",
    );
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bus(n: &str) -> Option<UsbBus> {
        Some(UsbBus {
            bus: n.into(),
            controller: Some("0000:00:14.0".into()),
        })
    }

    fn cam(name: &str, bus_name: Option<&str>, mbps: f64) -> CameraPlacement {
        CameraPlacement {
            name: name.into(),
            bus: bus_name.and_then(bus),
            speed_mbps: Some(480.0),
            mbps,
        }
    }

    #[test]
    fn the_bus_and_controller_come_from_the_sysfs_path() {
        let p = Path::new("/sys/devices/pci0000:00/0000:00:14.0/usb1/1-2/1-2.3/1-2.3:1.0");
        assert_eq!(bus_of_sysfs_path(p), bus("usb1"));
        let hubbed = Path::new("/sys/devices/pci0000:00/0000:00:1d.0/usb3/3-1/3-1.4/3-1.4:1.0");
        assert_eq!(bus_of_sysfs_path(hubbed).unwrap().bus, "usb3");
        assert_eq!(
            bus_of_sysfs_path(Path::new(
                "/sys/devices/platform/vivid.0/video4linux/video0"
            )),
            None
        );
    }

    #[test]
    fn a_by_path_name_gives_the_controller_without_the_device() {
        let p = Path::new("/dev/v4l/by-path/pci-0000:03:00.0-usb-0:1.4:1.0-video-index0");
        let b = bus_of_by_path_name(p).unwrap();
        assert_eq!(b.controller.as_deref(), Some("0000:03:00.0"));
        assert_eq!(bus_of_by_path_name(Path::new("/dev/video0")), None);
        assert_eq!(
            bus_of_by_path_name(Path::new("/dev/v4l/by-path/platform-vivid.0-video-index0")),
            None
        );
    }

    #[test]
    fn a_640x480_yuyv_camera_at_30_fps_needs_147_mbit_and_mjpeg_a_sixth() {
        let m = UsbModel::default();
        let yuyv = m.camera_mbps(PixelFormat::Yuyv, 640, 480, 30.0);
        assert!((yuyv - 147.456).abs() < 1e-9);
        let mjpeg = m.camera_mbps(PixelFormat::Mjpeg, 640, 480, 30.0);
        assert!((mjpeg - yuyv / 6.0).abs() < 1e-9);
    }

    #[test]
    fn three_yuyv_cameras_on_one_usb2_bus_are_warned_about_by_name() {
        let m = UsbModel::default();
        let yuyv = m.camera_mbps(PixelFormat::Yuyv, 640, 480, 30.0);
        let cams = [
            cam("cam00", Some("usb1"), yuyv),
            cam("cam01", Some("usb1"), yuyv),
            cam("cam02", Some("usb1"), yuyv),
            cam("cam03", Some("usb2"), yuyv),
            cam("cam04", None, yuyv),
        ];
        let loads = bus_loads(&cams, &m);
        assert_eq!(loads.len(), 3);
        assert_eq!(loads[0].cameras, ["cam00", "cam01", "cam02"]);
        assert!((loads[0].capacity_mbps - 384.0).abs() < 1e-9);
        let w = loads[0].warning().expect("442 > 384 Mbit/s");
        assert!(
            w.contains("usb1") && w.contains("cam00, cam01, cam02") && w.contains("ENOSPC"),
            "{w}"
        );
        assert!(loads[1].warning().is_none(), "one camera fits");
        assert!(
            loads[2].bus.is_none() && loads[2].warning().is_none(),
            "unknown bus last, unchecked"
        );
    }

    #[test]
    fn twenty_mjpeg_cameras_fit_on_four_buses_but_not_on_one() {
        let m = UsbModel::default();
        let r = m.camera_mbps(PixelFormat::Mjpeg, 640, 480, 30.0);
        let spread: Vec<_> = (0..20)
            .map(|i| {
                cam(
                    &format!("cam{i:02}"),
                    Some(["usb1", "usb2", "usb3", "usb4"][i % 4]),
                    r,
                )
            })
            .collect();
        assert!(bus_loads(&spread, &m).iter().all(|l| !l.overloaded()));
        let one: Vec<_> = (0..20)
            .map(|i| cam(&format!("cam{i:02}"), Some("usb1"), r))
            .collect();
        assert!(bus_loads(&one, &m)[0].overloaded());
    }

    #[test]
    fn the_enospc_message_says_so_in_those_words() {
        let m = enospc_message("cam07", None);
        assert!(
            m.contains("cam07") && m.contains("ENOSPC") && m.contains("No space left on device")
        );
    }
}
