//! The sound card: a cpal output stream whose callback (on cpal's own thread) owns a
//! [`Mixer`] and drains the updates the game sends. Sending never blocks: a full queue drops
//! the update (the next one carries the same state). No device, or one that fails, is an
//! [`AudioError`] the caller reports once and then plays on silently.
//! May import: audio::{mixer, scene}, cpal, thiserror.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};
use cpal::{FromSample, SampleFormat, SizedSample, StreamConfig};
use thiserror::Error;

use crate::audio::mixer::{Mixer, Volumes};
use crate::audio::scene::{Cue, MixFrame};

/// Updates queued for the audio thread at most (about half a second of frames).
pub const QUEUE: usize = 32;
/// Frames asked of each device callback where the device lets us choose.
pub const CALLBACK_FRAMES: u32 = 512;

/// Why there is no sound.
#[derive(Debug, Error)]
pub enum AudioError {
    /// The system has no output device (no sound card, no ALSA configuration).
    #[error("no audio output device")]
    NoDevice,
    /// The device would not say what it plays.
    #[error("audio device {device}: no output configuration: {reason}")]
    Config {
        /// The device.
        device: String,
        /// What cpal said.
        reason: String,
    },
    /// The device plays a sample format the mixer does not write.
    #[error("audio device {device}: unsupported sample format {format}")]
    Format {
        /// The device.
        device: String,
        /// The format.
        format: String,
    },
    /// The stream could not be built or started.
    #[error("audio device {device}: {reason}")]
    Stream {
        /// The device.
        device: String,
        /// What cpal said.
        reason: String,
    },
}

/// What the game sends the audio thread.
#[derive(Debug)]
pub enum Command {
    /// A new state of the race's sound.
    Frame(MixFrame),
    /// A sound to start now (a menu click).
    Cue(Cue),
    /// New volumes.
    Volumes(Volumes),
}

/// A playing output stream. Dropping it stops the sound.
pub struct AudioOutput {
    sender: SyncSender<Command>,
    dropped: u64,
    played: Arc<AtomicU64>,
    /// The device's name.
    pub device: String,
    /// Its sample rate.
    pub sample_rate: u32,
    _stream: cpal::Stream,
}

impl std::fmt::Debug for AudioOutput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AudioOutput")
            .field("device", &self.device)
            .field("sample_rate", &self.sample_rate)
            .finish()
    }
}

impl AudioOutput {
    /// Opens the default output device and starts the mixer on it at `volumes`.
    pub fn open(volumes: Volumes) -> Result<AudioOutput, AudioError> {
        let host = cpal::default_host();
        let device = host.default_output_device().ok_or(AudioError::NoDevice)?;
        let name = device
            .id()
            .map(|id| id.to_string())
            .unwrap_or_else(|_| "default".into());
        let supported = device.default_output_config().map_err(|e| AudioError::Config {
            device: name.clone(),
            reason: e.to_string(),
        })?;
        let mut config: StreamConfig = supported.config();
        // About 10 ms a callback: low enough latency for a game, few enough wake-ups (a
        // device's default can be a few frames, a system call per millisecond).
        if let cpal::SupportedBufferSize::Range { min, max } = *supported.buffer_size() {
            config.buffer_size = cpal::BufferSize::Fixed(CALLBACK_FRAMES.clamp(min, max.max(min)));
        }
        let (sender, receiver) = sync_channel(QUEUE);
        let mixer = Mixer::new(config.sample_rate, volumes);
        let played = Arc::new(AtomicU64::new(0));
        let feed = Feed {
            mixer,
            receiver,
            played: played.clone(),
        };
        let stream = match supported.sample_format() {
            SampleFormat::F32 => build::<f32>(&device, &config, feed),
            SampleFormat::I16 => build::<i16>(&device, &config, feed),
            SampleFormat::U16 => build::<u16>(&device, &config, feed),
            SampleFormat::I32 => build::<i32>(&device, &config, feed),
            other => {
                return Err(AudioError::Format {
                    device: name,
                    format: other.to_string(),
                })
            }
        }
        .map_err(|e| AudioError::Stream {
            device: name.clone(),
            reason: e.to_string(),
        })?;
        stream.play().map_err(|e| AudioError::Stream {
            device: name.clone(),
            reason: e.to_string(),
        })?;
        Ok(AudioOutput {
            sender,
            dropped: 0,
            played,
            device: name,
            sample_rate: config.sample_rate,
            _stream: stream,
        })
    }

    /// Sends a command without waiting; a full queue drops it (counted).
    pub fn send(&mut self, command: Command) {
        match self.sender.try_send(command) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => self.dropped += 1,
        }
    }

    /// Commands dropped because the audio thread was behind (or gone).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Seconds of sound the device has taken so far.
    pub fn played_s(&self) -> f64 {
        self.played.load(Ordering::Relaxed) as f64 / f64::from(self.sample_rate.max(1))
    }
}

/// What the callback owns.
struct Feed {
    mixer: Mixer,
    receiver: Receiver<Command>,
    played: Arc<AtomicU64>,
}

/// The stream for sample type `T`: the callback drains the queue, mixes stereo, and spreads it
/// over the device's channels (mono: both ears averaged; more than two: the rest silent).
fn build<T>(device: &cpal::Device, config: &StreamConfig, feed: Feed) -> Result<cpal::Stream, cpal::Error>
where
    T: SizedSample + FromSample<f32>,
{
    let channels = usize::from(config.channels.max(1));
    let mut stereo: Vec<f32> = Vec::new();
    let Feed {
        mut mixer,
        receiver,
        played,
    } = feed;
    device.build_output_stream(
        *config,
        move |data: &mut [T], _: &cpal::OutputCallbackInfo| {
            while let Ok(command) = receiver.try_recv() {
                match command {
                    Command::Frame(frame) => mixer.apply(&frame),
                    Command::Cue(cue) => mixer.cue(cue),
                    Command::Volumes(v) => mixer.set_volumes(v),
                }
            }
            let frames = data.len() / channels;
            // Grows to the device's largest buffer once, then stays.
            stereo.resize(frames * 2, 0.0);
            mixer.render(&mut stereo);
            played.fetch_add(frames as u64, Ordering::Relaxed);
            for (out, lr) in data.chunks_exact_mut(channels).zip(stereo.chunks_exact(2)) {
                if channels == 1 {
                    out[0] = T::from_sample(0.5 * (lr[0] + lr[1]));
                } else {
                    out[0] = T::from_sample(lr[0]);
                    out[1] = T::from_sample(lr[1]);
                    for o in &mut out[2..] {
                        *o = T::from_sample(0.0);
                    }
                }
            }
        },
        |error| tracing::warn!(%error, "audio stream"),
        None,
    )
}
