//! Live input from SteamVR through OpenVR (`openvr` feature): [`OpenVrInput`].
//!
//! Poses come from `GetDeviceToAbsoluteTrackingPose` in the standing universe (y up,
//! right-handed, metres, origin on the floor at the play area's centre); the left and
//! right hands are the devices SteamVR gives those controller roles. The analog trigger is
//! the controller axis of trigger type (axis 1 on the controllers SteamVR ships with),
//! grip and trackpad are the legacy button bits, and the grip button selects the line
//! pinch, as on the browser page. Times come from a monotonic clock started with the
//! input.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use openvr::{
    ApplicationType, Context, System, TrackedControllerRole, TrackedDeviceClass,
    TrackedDeviceIndex, TrackingUniverseOrigin, button_id, property,
};

use crate::live::{LiveError, LiveInput, LiveResult, TrackerId};
use crate::pose::{TrackingUp, try_from_pose_matrix};
use crate::trace::{HandSample, PinchMode, TraceSample};

/// OpenVR's `k_eControllerAxis_Trigger` (openvr.h): the axis type of an analog trigger.
const AXIS_TYPE_TRIGGER: i32 = 3;
/// Axes in OpenVR's legacy controller state.
const AXES: usize = 5;

/// Whether an [`OpenVrInput`] exists: `openvr::init` panics on a second context.
static OPEN: AtomicBool = AtomicBool::new(false);

/// A connection to a running SteamVR.
pub struct OpenVrInput {
    // `system` borrows function tables that live until `context` shuts OpenVR down, so it
    // is declared (and dropped) first.
    system: System,
    _context: Context,
    clock: Instant,
    last: [HandSample; 2],
    trigger_axis: [Option<(u32, usize)>; 2],
}

impl OpenVrInput {
    /// Connects to SteamVR as a background application (it does not start SteamVR).
    ///
    /// # Errors
    /// [`LiveError::NoRuntime`] when SteamVR is not installed or not running, or no
    /// headset is connected (with OpenVR's reason), or an `OpenVrInput` already exists.
    pub fn new() -> LiveResult<Self> {
        if !openvr::is_runtime_installed() {
            return Err(LiveError::NoRuntime {
                msg: "SteamVR (the OpenVR runtime) is not installed: no openvrpaths.vrpath \
                      names a runtime; install SteamVR and start it"
                    .to_owned(),
            });
        }
        if OPEN.swap(true, Ordering::SeqCst) {
            return Err(LiveError::NoRuntime {
                msg: "OpenVR is already open in this process".to_owned(),
            });
        }
        // SAFETY: `init` requires that the context is dropped before any graphics API it
        // uses is shut down, and that nothing derived from it is used after it is dropped.
        // This input uses no graphics API, and `system` (the only thing derived from the
        // context) lives in the same struct and is dropped first. `OPEN` guarantees that
        // no other context exists, so `init` does not panic.
        #[allow(unsafe_code)]
        let context = match unsafe { openvr::init(ApplicationType::Background) } {
            Ok(c) => c,
            Err(e) => {
                OPEN.store(false, Ordering::SeqCst);
                return Err(LiveError::NoRuntime {
                    msg: format!(
                        "OpenVR could not start ({e:?}): is SteamVR running with a headset connected?"
                    ),
                });
            }
        };
        let system = match context.system() {
            Ok(s) => s,
            Err(e) => {
                drop(context);
                OPEN.store(false, Ordering::SeqCst);
                return Err(LiveError::NoRuntime {
                    msg: format!("OpenVR has no system interface ({e:?})"),
                });
            }
        };
        Ok(Self {
            system,
            _context: context,
            clock: Instant::now(),
            last: [HandSample::default(); 2],
            trigger_axis: [None; 2],
        })
    }

    /// The device of the `k`-th hand (0 left, 1 right), if SteamVR has one.
    fn hand_device(&self, k: usize) -> Option<TrackedDeviceIndex> {
        let role = [
            TrackedControllerRole::LeftHand,
            TrackedControllerRole::RightHand,
        ][k];
        self.system
            .tracked_device_index_for_controller_role(role)
            .filter(|i| (i.0 as usize) < openvr::MAX_TRACKED_DEVICE_COUNT)
    }

    /// The axis that carries `device`'s analog trigger (looked up once per device).
    fn trigger_axis(&mut self, k: usize, device: TrackedDeviceIndex) -> usize {
        if let Some((d, axis)) = self.trigger_axis[k]
            && d == device.0
        {
            return axis;
        }
        let types = [
            property::Axis0Type_Int32,
            property::Axis1Type_Int32,
            property::Axis2Type_Int32,
            property::Axis3Type_Int32,
            property::Axis4Type_Int32,
        ];
        let axis = types
            .iter()
            .position(|p| {
                self.system.int32_tracked_device_property(device, *p).ok()
                    == Some(AXIS_TYPE_TRIGGER)
            })
            .unwrap_or(1);
        self.trigger_axis[k] = Some((device.0, axis));
        axis
    }

    /// The serial numbers of the connected devices of `class`, with their indices.
    fn devices_of(&self, class: TrackedDeviceClass) -> Vec<(u32, String)> {
        (0..openvr::MAX_TRACKED_DEVICE_COUNT as u32)
            .map(TrackedDeviceIndex)
            .filter(|i| self.system.tracked_device_class(*i) == class)
            .map(|i| (i.0, self.serial(i).unwrap_or_else(|| "?".to_owned())))
            .collect()
    }

    fn serial(&self, device: TrackedDeviceIndex) -> Option<String> {
        self.system
            .string_tracked_device_property(device, property::SerialNumber_String)
            .ok()
            .map(|s| s.to_string_lossy().into_owned())
    }
}

impl Drop for OpenVrInput {
    fn drop(&mut self) {
        // The context shuts OpenVR down when it is dropped, right after this.
        OPEN.store(false, Ordering::SeqCst);
    }
}

impl LiveInput for OpenVrInput {
    fn up(&self) -> TrackingUp {
        TrackingUp::OpenVrY
    }

    fn poll(&mut self) -> LiveResult<Option<TraceSample>> {
        while let Some(e) = self.system.poll_next_event() {
            if matches!(e.event, openvr::system::Event::Quit(_)) {
                self.system.acknowledge_quit_exiting();
                return Ok(None);
            }
        }
        let poses = self
            .system
            .device_to_absolute_tracking_pose(TrackingUniverseOrigin::Standing, 0.0);
        let t_ns = u64::try_from(self.clock.elapsed().as_nanos()).unwrap_or(u64::MAX);
        for k in 0..2 {
            let Some(device) = self.hand_device(k) else {
                self.last[k].tracked = false;
                continue;
            };
            let pose = &poses[device.0 as usize];
            match try_from_pose_matrix(*pose.device_to_absolute_tracking())
                .filter(|_| pose.pose_is_valid() && pose.device_is_connected())
            {
                Some((p, q)) => {
                    self.last[k].position = p;
                    self.last[k].orientation = q;
                    self.last[k].tracked = true;
                }
                None => self.last[k].tracked = false,
            }
            let axis = self.trigger_axis(k, device);
            if let Some(state) = self.system.controller_state(device) {
                let pressed = |b: u32| state.button_pressed & (1u64 << b) != 0;
                let trigger = state.axis[axis.min(AXES - 1)].x;
                self.last[k].trigger = if trigger.is_finite() {
                    trigger.clamp(0.0, 1.0)
                } else {
                    0.0
                };
                self.last[k].grip = pressed(button_id::GRIP);
                self.last[k].trackpad = pressed(button_id::STEAM_VR_TOUCHPAD);
                self.last[k].mode = if self.last[k].grip {
                    PinchMode::Line
                } else {
                    PinchMode::Point
                };
            }
        }
        Ok(Some(TraceSample {
            t_ns,
            hands: self.last,
        }))
    }

    fn tracker_pose(&mut self, tracker: &TrackerId) -> LiveResult<([f32; 3], [f32; 4])> {
        let found = || {
            let list: Vec<String> = self
                .devices_of(TrackedDeviceClass::GenericTracker)
                .into_iter()
                .map(|(i, s)| format!("{i} ({s})"))
                .collect();
            if list.is_empty() {
                "no trackers are connected".to_owned()
            } else {
                format!("connected trackers: {}", list.join(", "))
            }
        };
        let device = match tracker {
            TrackerId::Index(i) if (*i as usize) < openvr::MAX_TRACKED_DEVICE_COUNT => {
                TrackedDeviceIndex(*i)
            }
            TrackerId::Index(_) => {
                return Err(LiveError::Tracker {
                    wanted: tracker.to_string(),
                    msg: format!(
                        "device indices go up to {}; {}",
                        openvr::MAX_TRACKED_DEVICE_COUNT - 1,
                        found()
                    ),
                });
            }
            TrackerId::Serial(s) => {
                let all = (0..openvr::MAX_TRACKED_DEVICE_COUNT as u32).map(TrackedDeviceIndex);
                match all
                    .filter(|i| self.system.is_tracked_device_connected(*i))
                    .find(|i| self.serial(*i).as_deref() == Some(s.as_str()))
                {
                    Some(i) => i,
                    None => {
                        return Err(LiveError::Tracker {
                            wanted: tracker.to_string(),
                            msg: format!("no connected device has this serial number; {}", found()),
                        });
                    }
                }
            }
        };
        let poses = self
            .system
            .device_to_absolute_tracking_pose(TrackingUniverseOrigin::Standing, 0.0);
        let pose = &poses[device.0 as usize];
        if !pose.device_is_connected() {
            return Err(LiveError::Tracker {
                wanted: tracker.to_string(),
                msg: format!("not connected; {}", found()),
            });
        }
        if !pose.pose_is_valid() {
            return Err(LiveError::Tracker {
                wanted: tracker.to_string(),
                msg: "connected but not tracked (is it in view of the base stations?)".to_owned(),
            });
        }
        try_from_pose_matrix(*pose.device_to_absolute_tracking()).ok_or_else(|| {
            LiveError::Tracker {
                wanted: tracker.to_string(),
                msg: "its pose matrix is not a rotation".to_owned(),
            }
        })
    }
}
