//! What a host may send to an address that has not proved anything yet, and how often: stateless
//! address cookies (the pattern of DTLS's HelloVerifyRequest and QUIC's Retry) and rate tables
//! keyed by IP prefix. A cookie is a keyed digest of the source address and a time bucket, so
//! the host keeps no state for an address until it echoes one (which proves it receives there);
//! a rate table counts per IPv4 address or IPv6 /64 (one host owns a whole /64), never per
//! port, and under load it refuses new prefixes instead of forgetting the ones it has.
//! May import: hmac, sha2, xxhash-rust, std::net (addresses only).

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv6Addr, SocketAddr};

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::net::messages::COOKIE;

type HmacSha256 = Hmac<Sha256>;

/// A cookie is valid in the time bucket it was issued in and the next one (ms each).
const COOKIE_BUCKET_MS: u64 = 10_000;

/// The rate-limiting key of an address: the IPv4 address, or the /64 prefix of an IPv6 one (an
/// IPv4-mapped IPv6 address counts as its IPv4 address).
pub fn prefix_of(ip: IpAddr) -> IpAddr {
    match ip {
        IpAddr::V4(v4) => IpAddr::V4(v4),
        IpAddr::V6(v6) => match v6.to_ipv4_mapped() {
            Some(v4) => IpAddr::V4(v4),
            None => {
                let s = v6.segments();
                IpAddr::V6(Ipv6Addr::new(s[0], s[1], s[2], s[3], 0, 0, 0, 0))
            }
        },
    }
}

/// The bytes of an address, as keys and digests take them (IP, then port little-endian).
pub fn addr_bytes(a: &SocketAddr) -> Vec<u8> {
    let mut v = match a.ip() {
        IpAddr::V4(ip) => ip.octets().to_vec(),
        IpAddr::V6(ip) => ip.octets().to_vec(),
    };
    v.extend_from_slice(&a.port().to_le_bytes());
    v
}

/// Issues and checks address cookies under one secret key (random per host).
pub struct CookieJar {
    /// HMAC-SHA256 under the secret key, its key schedule done once (a flood costs each
    /// datagram a clone of it, not a new key setup).
    keyed: HmacSha256,
    /// What the cookies are for (a join code's hello or a plain Join): one never passes for
    /// the other.
    purpose: &'static [u8],
}

impl CookieJar {
    /// A jar with its secret `key`, for `purpose`.
    pub fn new(key: [u8; 32], purpose: &'static [u8]) -> CookieJar {
        let keyed = <HmacSha256 as Mac>::new_from_slice(&key).expect("HMAC takes any key length");
        CookieJar { keyed, purpose }
    }

    fn digest(&self, bucket: u64, from: &SocketAddr) -> HmacSha256 {
        let mut m = self.keyed.clone();
        m.update(self.purpose);
        m.update(&bucket.to_le_bytes());
        m.update(&addr_bytes(from));
        m
    }

    /// The cookie for `from` now.
    pub fn issue(&self, now: u64, from: &SocketAddr) -> [u8; COOKIE] {
        let tag = self.digest(now / COOKIE_BUCKET_MS, from).finalize().into_bytes();
        tag[..COOKIE].try_into().expect("SHA-256 is longer than a cookie")
    }

    /// Whether `cookie` was issued to `from` in this time bucket or the one before (compared in
    /// constant time).
    pub fn check(&self, now: u64, from: &SocketAddr, cookie: &[u8]) -> bool {
        // `verify_truncated_left` takes any prefix of the tag: a short cookie would be guessable.
        if cookie.len() != COOKIE {
            return false;
        }
        let bucket = now / COOKIE_BUCKET_MS;
        [Some(bucket), bucket.checked_sub(1)]
            .into_iter()
            .flatten()
            .any(|b| self.digest(b, from).verify_truncated_left(cookie).is_ok())
    }
}

struct Bucket {
    tokens: f64,
    at: u64,
}

/// Slots of a [`PrefixBuckets`] table.
const PREFIX_SLOTS: usize = 4096;

/// Token buckets per IP prefix (a burst, then one per interval) in a fixed table of
/// `PREFIX_SLOTS` (4,096) buckets indexed by a keyed hash of the prefix: bounded memory, no state
/// created per sender, no cap for all senders together, and no refusal because the table is
/// full. For answers that are never larger than what they answer (cookies, refusals), where a
/// global cap or a table that refuses new prefixes is an allowance that forged sources use up
/// (issue 41, item 4): a flood from random addresses lands about evenly over the buckets, so
/// one prefix's bucket sees a few of its datagrams a second at 4,000 a second in all, while a
/// single victim's prefix is answered a burst and then one per interval. Two prefixes share a
/// bucket now and then; the hash is keyed by the host's secret, so a sender cannot aim at
/// someone else's bucket.
pub struct PrefixBuckets {
    seed: u64,
    slots: Vec<Bucket>,
    burst: f64,
    every_ms: f64,
}

impl PrefixBuckets {
    /// `burst` at once per prefix, then one per `every_ms`; the buckets' hash keyed by `key`.
    pub fn new(key: &[u8; 32], burst: f64, every_ms: f64) -> PrefixBuckets {
        let seed = u64::from_le_bytes(key[..8].try_into().expect("eight bytes")) ^ 0x7072_6566_6978_6573;
        let full = Bucket { tokens: burst, at: 0 };
        PrefixBuckets {
            seed,
            slots: (0..PREFIX_SLOTS).map(|_| Bucket { ..full }).collect(),
            burst,
            every_ms,
        }
    }

    /// Whether one more from `ip` is allowed now (if so it is counted).
    pub fn allow(&mut self, now: u64, ip: IpAddr) -> bool {
        let bytes = match prefix_of(ip) {
            IpAddr::V4(v4) => v4.octets().to_vec(),
            IpAddr::V6(v6) => v6.octets().to_vec(),
        };
        let slot = (xxhash_rust::xxh3::xxh3_64_with_seed(&bytes, self.seed) % PREFIX_SLOTS as u64) as usize;
        let (burst, every) = (self.burst, self.every_ms);
        let b = &mut self.slots[slot];
        b.tokens = (b.tokens + now.saturating_sub(b.at) as f64 / every).min(burst);
        b.at = b.at.max(now);
        if b.tokens < 1.0 {
            return false;
        }
        b.tokens -= 1.0;
        true
    }
}

/// Token buckets per IP prefix (a burst, then one per interval) under a global cap per second.
pub struct RateTable {
    buckets: BTreeMap<IpAddr, Bucket>,
    burst: f64,
    every_ms: f64,
    global_per_s: u32,
    second: u64,
    this_second: u32,
    max_prefixes: usize,
}

impl RateTable {
    /// `burst` at once per prefix, then one per `every_ms`; at most `global_per_s` for all
    /// together; at most `max_prefixes` remembered.
    pub fn new(burst: f64, every_ms: f64, global_per_s: u32, max_prefixes: usize) -> RateTable {
        RateTable {
            buckets: BTreeMap::new(),
            burst,
            every_ms,
            global_per_s,
            second: 0,
            this_second: 0,
            max_prefixes,
        }
    }

    /// Whether one more from `ip` is allowed now (if so it is counted). The per-prefix limit
    /// comes first, so addresses that are refused do not use up the global allowance. A full
    /// table forgets only prefixes whose bucket has refilled (they lose nothing); if none has,
    /// a new prefix is refused.
    pub fn allow(&mut self, now: u64, ip: IpAddr) -> bool {
        let key = prefix_of(ip);
        if self.buckets.len() >= self.max_prefixes && !self.buckets.contains_key(&key) {
            let refill_ms = self.burst * self.every_ms;
            self.buckets
                .retain(|_, b| (now.saturating_sub(b.at) as f64) < refill_ms);
            if self.buckets.len() >= self.max_prefixes {
                return false;
            }
        }
        let (burst, every) = (self.burst, self.every_ms);
        let b = self.buckets.entry(key).or_insert(Bucket { tokens: burst, at: now });
        b.tokens = (b.tokens + now.saturating_sub(b.at) as f64 / every).min(burst);
        b.at = now;
        if b.tokens < 1.0 {
            return false;
        }
        if now / 1000 != self.second {
            self.second = now / 1000;
            self.this_second = 0;
        }
        if self.this_second >= self.global_per_s {
            return false;
        }
        b.tokens -= 1.0;
        self.this_second += 1;
        true
    }

    /// Prefixes remembered.
    pub fn len(&self) -> usize {
        self.buckets.len()
    }

    /// Whether no prefix is remembered.
    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn a_cookie_is_valid_for_its_address_and_about_ten_seconds() {
        let jar = CookieJar::new([7; 32], b"test");
        let a = addr("192.168.1.5:4000");
        let c = jar.issue(1_000, &a);
        assert!(jar.check(1_000, &a, &c));
        assert!(jar.check(19_999, &a, &c), "the next bucket still takes it");
        assert!(!jar.check(20_000, &a, &c), "two buckets later it is stale");
        assert!(!jar.check(1_000, &addr("192.168.1.5:4001"), &c), "another port");
        assert!(!jar.check(1_000, &addr("192.168.1.6:4000"), &c), "another address");
        let mut flipped = c;
        flipped[0] ^= 1;
        assert!(!jar.check(1_000, &a, &flipped));
        assert!(!jar.check(1_000, &a, &[0; COOKIE]));
        assert!(!jar.check(1_000, &a, &c[..4]), "a truncated cookie");
        let other = CookieJar::new([7; 32], b"other purpose");
        assert!(!other.check(1_000, &a, &c), "a cookie of another purpose");
        let other_key = CookieJar::new([8; 32], b"test");
        assert!(!other_key.check(1_000, &a, &c), "another host's secret");
    }

    #[test]
    fn ipv6_addresses_count_per_64_and_mapped_ipv4_as_ipv4() {
        let p = |s: &str| prefix_of(s.parse().unwrap());
        assert_eq!(p("2001:db8:1:2:aaaa::1"), p("2001:db8:1:2:ffff:ffff:ffff:ffff"));
        assert_ne!(p("2001:db8:1:2::1"), p("2001:db8:1:3::1"));
        assert_eq!(p("::ffff:10.0.0.1"), p("10.0.0.1"));
        assert_ne!(p("10.0.0.1"), p("10.0.0.2"));
    }

    #[test]
    fn limits_are_per_prefix_never_per_port_and_a_full_table_does_not_reset() {
        let mut t = RateTable::new(2.0, 500.0, 100, 4);
        // Varying the port (or the low 64 bits of IPv6) does not buy more.
        assert!(t.allow(0, "10.0.0.1".parse().unwrap()));
        assert!(t.allow(0, "10.0.0.1".parse().unwrap()));
        assert!(!t.allow(0, "10.0.0.1".parse().unwrap()));
        assert!(t.allow(0, "2001:db8::1".parse().unwrap()));
        assert!(t.allow(0, "2001:db8::2".parse().unwrap()));
        assert!(!t.allow(0, "2001:db8::3".parse().unwrap()));
        assert!(t.allow(500, "10.0.0.1".parse().unwrap()), "one more after the interval");
        // Fill the table; a new prefix is refused while every bucket is still refilling, and
        // the ones it has keep their state (no reset that would hand out fresh bursts).
        assert!(t.allow(500, "10.0.0.2".parse().unwrap()));
        assert!(t.allow(500, "10.0.0.3".parse().unwrap()));
        assert_eq!(t.len(), 4);
        assert!(!t.allow(500, "10.0.0.4".parse().unwrap()), "full: a new prefix waits");
        assert!(
            !t.allow(500, "10.0.0.1".parse().unwrap()),
            "a known prefix keeps its count"
        );
        // Once buckets have refilled they are forgotten and the new one gets in.
        assert!(t.allow(2_000, "10.0.0.4".parse().unwrap()));
    }

    #[test]
    fn prefix_buckets_limit_one_prefix_whatever_its_ports() {
        let mut t = PrefixBuckets::new(&[3; 32], 4.0, 250.0);
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        assert_eq!((0..10).filter(|_| t.allow(1_000, a)).count(), 4, "the burst");
        assert!(!t.allow(1_100, a));
        assert!(t.allow(1_250, a), "one more after the interval");
        let v6 = |low: u16| IpAddr::from([0x2001, 0xdb8, 1, 2, low, low, low, low]);
        assert_eq!(
            (0..10).filter(|i| t.allow(1_000, v6(*i))).count(),
            4,
            "a /64 is one prefix"
        );
    }

    /// The property cookies rely on: 4,000 forged datagrams a second from random addresses for
    /// five seconds leave a real joiner's first datagram allowed, whenever it comes (one new
    /// joiner every 50 ms here, each also allowed its next three within a second).
    #[test]
    fn a_flood_from_random_prefixes_does_not_use_up_a_new_prefix() {
        let mut t = PrefixBuckets::new(&[9; 32], 4.0, 250.0);
        let mut rng = fastrand::Rng::with_seed(7);
        let mut refused_forged = 0;
        for now in 0..5_000u64 {
            for _ in 0..4 {
                let forged = IpAddr::from([rng.u8(..), rng.u8(..), rng.u8(..), rng.u8(..)]);
                refused_forged += u32::from(!t.allow(now, forged));
            }
            if now % 50 == 0 {
                let real = IpAddr::from([192, 168, (now / 50 / 250) as u8, (now / 50 % 250) as u8 + 1]);
                for k in 0..4 {
                    assert!(
                        t.allow(now + k * 200, real),
                        "joiner {real} refused at {now} ms, try {k}"
                    );
                }
            }
        }
        assert!(refused_forged < 200, "{refused_forged} of 20,000 forged refused");
    }

    #[test]
    fn the_global_cap_holds_across_prefixes() {
        let mut t = RateTable::new(4.0, 500.0, 3, 1024);
        let allowed = (0..10u8)
            .filter(|i| t.allow(5_000, std::net::Ipv4Addr::new(10, 0, 1, *i).into()))
            .count();
        assert_eq!(allowed, 3);
        assert!(t.allow(6_000, "10.0.2.1".parse().unwrap()), "a new second");
    }
}
