//! Issue 14, item 2: what a datagram's length prefixes make the decoder allocate. Every
//! sequence of every message is sent with its length prefix at u32::MAX and at the most bytes
//! left in the datagram (the largest claim postcard passes on as a size hint); each packet is
//! refused, and decoding it allocates a few kilobytes at most: serde's own `Vec` preallocates
//! whatever the hint says (up to 1 MiB), so the protocol's sequences are read with their caps.

use lockrace::internals::net::messages::{
    CodedFrames, CodedInputs, Frames, Inputs, Lobby, LobbyEntry, Message, Packet, Roster, RosterMember, SetupDesc,
    SnapshotChunk, Start,
};
use lockrace::internals::sim::race::RaceType;

use crate::alloc_meter::metered;

/// The bytes of a packet holding `empty`, with one of its sequences' length prefix, which
/// `one` (the same message with one element there) shows, raised to `claim` (None: as many
/// as there are bytes after it).
fn with_huge_prefix(empty: &Message, one: &Message, claim: Option<u32>) -> Vec<u8> {
    let e = Packet {
        session: 7,
        message: empty.clone(),
    }
    .encode()
    .unwrap();
    let o = Packet {
        session: 7,
        message: one.clone(),
    }
    .encode()
    .unwrap();
    let at = e.iter().zip(&o).position(|(a, b)| a != b).expect("the messages differ");
    assert_eq!((e[at], o[at]), (0, 1), "not a length prefix at {at}");
    let mut out = e[..at].to_vec();
    // The rest of the datagram, padded to its largest size (the prefix takes up to 3 bytes
    // here, at most 1200 - at), is what the claim may count on.
    let mut rest = e[at + 1..].to_vec();
    let room = lockrace::internals::net::messages::MAX_PACKET - at - if claim.is_some() { 5 } else { 2 };
    rest.resize(room, 0);
    let mut n = claim.unwrap_or(rest.len() as u32);
    while n >= 0x80 {
        out.push(n as u8 | 0x80);
        n >>= 7;
    }
    out.push(n as u8);
    out.extend_from_slice(&rest);
    out
}

fn setup(cars: Vec<(String, bool)>) -> SetupDesc {
    SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars,
        start: lockrace::internals::net::messages::StartRules::NONE,
    }
}

/// A `Frames` message with these coded bytes (forged: the length prefix is what is measured).
fn frames(frames: Vec<u8>, hashes: Vec<(i32, u64)>) -> Message {
    Message::Frames(Frames {
        race: 0,
        first_tick: 10,
        frames: CodedFrames::from_bytes(frames),
        hashes,
        tick_hashes: Some(lockrace::internals::net::messages::TickHashes {
            first: 2,
            hashes: vec![[0xff; 4]; lockrace::internals::net::messages::MAX_TICK_HASHES],
        }),
        inputs_below: 0,
        input_delay: 2,
    })
}

fn lobby(players: Vec<LobbyEntry>, cars: Vec<(String, bool)>) -> Message {
    Message::Lobby(Lobby {
        players,
        setup: setup(cars),
        race_type: RaceType::Single,
    })
}

#[test]
fn every_length_prefix_at_its_maximum_is_refused_within_a_few_kilobytes() {
    let car = || vec![("coupe".to_string(), false)];
    let entry = || {
        vec![LobbyEntry {
            nick: "a".into(),
            slot: None,
            ready: true,
        }]
    };
    let inputs = |inputs: Vec<u8>| {
        Message::Inputs(Inputs {
            race: 0,
            first_tick: 0,
            inputs: CodedInputs::from_bytes(inputs),
            frames_below: 0,
        })
    };
    let chunk = |data: Vec<u8>| {
        Message::SnapshotChunk(SnapshotChunk {
            tick: 10,
            index: 0,
            count: 1,
            checksum: 0,
            data,
        })
    };
    let roster = |members| {
        Message::Roster(Roster {
            race: 0,
            members,
            you: 0,
            host_slot: None,
        })
    };
    let start = |cars| {
        Message::Start(Start {
            race: 0,
            race_type: RaceType::Single,
            setup: setup(cars),
            deep_hash_every: 30,
            restart: false,
        })
    };
    let cases: Vec<(&str, Message, Message)> = vec![
        ("Inputs.inputs", inputs(vec![]), inputs(vec![0])),
        ("Frames.frames", frames(vec![], vec![]), frames(vec![0], vec![])),
        ("Frames.hashes", frames(vec![], vec![]), frames(vec![], vec![(0, 0)])),
        ("SnapshotChunk.data", chunk(vec![]), chunk(vec![0])),
        (
            "Roster.members",
            roster(vec![]),
            roster(vec![RosterMember {
                addr: "127.0.0.1:9".parse().unwrap(),
                slot: None,
                token_digest: 0,
                pair_id: 0,
            }]),
        ),
        ("Lobby.players", lobby(vec![], car()), lobby(entry(), car())),
        ("Lobby.setup.cars", lobby(entry(), vec![]), lobby(entry(), car())),
        ("Start.setup.cars", start(vec![]), start(car())),
    ];
    let mut report = Vec::new();
    for (what, empty, one) in &cases {
        for claim in [Some(u32::MAX), None] {
            let bytes = with_huge_prefix(empty, one, claim);
            assert!(bytes.len() <= lockrace::internals::net::messages::MAX_PACKET, "{what}");
            let (decoded, peak, largest) = metered(|| Packet::decode(&bytes));
            assert!(decoded.is_err(), "{what}: a length of {claim:?} was accepted");
            if peak > 4 * 1024 || largest > 4 * 1024 {
                report.push(format!(
                    "{what} claiming {claim:?}: peak {peak} bytes, largest allocation {largest}"
                ));
            }
        }
    }
    // The meter measures: one allocation of 100 kB shows.
    let ((), peak, largest) = metered(|| drop(vec![1u8; 100_000]));
    assert!(peak >= 100_000 && largest >= 100_000, "{peak} {largest}");
    assert!(
        report.is_empty(),
        "decoding allocated beyond the caps:\n{}",
        report.join("\n")
    );
}

/// The largest roster the host sends (32 members, IPv6 addresses on the highest port, random
/// digests and pair ids) fits a datagram inside a join code's channel, whose seal takes
/// `DATA_OVERHEAD` of it; the host would otherwise fail to send it, and without a roster no
/// election can be held.
#[test]
fn the_largest_roster_fits_a_sealed_datagram() {
    use lockrace::internals::net::messages::{MAX_PACKET, MAX_ROSTER, MAX_SLOTS};
    use lockrace::internals::net::secure::DATA_OVERHEAD;
    let members = (0..MAX_ROSTER)
        .map(|k| RosterMember {
            addr: format!("[2001:db8:ffff:ffff:ffff:ffff:ffff:{k:x}]:65535")
                .parse()
                .unwrap(),
            slot: Some((k % MAX_SLOTS) as u8),
            token_digest: u64::MAX - k as u64,
            pair_id: u32::MAX - k as u32,
        })
        .collect();
    let roster = Packet {
        session: u32::MAX,
        message: Message::Roster(Roster {
            race: u16::MAX,
            members,
            you: MAX_ROSTER as u8 - 1,
            host_slot: Some(MAX_SLOTS as u8 - 1),
        }),
    };
    let bytes = roster.encode().expect("within a datagram");
    assert!(
        bytes.len() <= MAX_PACKET - DATA_OVERHEAD,
        "{} bytes, {} fit a sealed datagram",
        bytes.len(),
        MAX_PACKET - DATA_OVERHEAD
    );
}

/// Issue 41, item 4: a host answers any Join without a valid cookie with a Cookie, at any
/// rate, because the answer is smaller: the smallest Join there is (empty names, zeros) against
/// the largest Cookie (any id in the header), so a forged source is never sent more than it sent.
#[test]
fn a_cookie_answer_is_smaller_than_the_smallest_join() {
    use lockrace::internals::net::messages::{Cookie, Join, COOKIE};
    let smallest_join = Packet {
        session: 0,
        message: Message::Join(Join {
            program: String::new(),
            assets: 0,
            nick: String::new(),
            car: String::new(),
            spectate: false,
            rejoin: None,
            incarnation: 0,
            cookie: [0; COOKIE],
        }),
    }
    .encode()
    .unwrap();
    let largest_cookie = Packet {
        session: u32::MAX,
        message: Message::Cookie(Cookie { cookie: [0xff; COOKIE] }),
    }
    .encode()
    .unwrap();
    assert!(
        largest_cookie.len() < smallest_join.len(),
        "a Cookie of {} bytes answers a Join of {}",
        largest_cookie.len(),
        smallest_join.len()
    );
}
