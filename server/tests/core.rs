//! The server core in process: the grid's fault cases as deterministic twins of the
//! multi-process tests (each runs in milliseconds of CPU), and property tests over random
//! interleavings of crossings, crashes and cut links. See `harness` for the invariants that
//! every step of every run is checked against.

mod harness;

use harness::{Net, Trap};
use swell_server::core::ids::LEASE_BLOCK;
use swell_server::core::players::MAX_KEPT_PER_ADDRESS;
use swell_server::core::transfer::{LOG_KEEP, OFFER_TIMEOUT_US, RESOLVE_RETRY_US, RETRY_AFTER_US};
use swell_server::core::{
    Batch, BatchId, Incoming, Input, LinkMessage, Outcome, OutgoingLog, Output, Server, ShipRecord, ShipStatus,
    StoreOp, StoredState, TransferId,
};
use swell_shared::grid::{CellId, SHIP_ID_BITS};
use swell_shared::WorldTime;

/// Runs until `f` holds, at most `max_ms` of world time, checking every 50 ms.
fn run_until(net: &mut Net, max_ms: i64, what: &str, mut f: impl FnMut(&Net) -> bool) {
    let mut t = 0;
    while !f(net) {
        assert!(t < max_ms, "{what}: not within {max_ms} ms of world time");
        net.run_ms(50);
        t += 50;
    }
}

/// A grid of `cells` x 1 after half a second, with one player joined on cell 0 at `join`'s
/// `(helm, sail)` and welcomed.
fn welcomed(cells: u32, seed: u64, helm: f32, sail: f32) -> (Net, usize) {
    let mut net = Net::new(cells, seed);
    net.run_ms(500);
    let p = net.join(0, helm, sail);
    run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
    (net, p)
}

/// A 2 x 1 grid with one player who sails straight east across the boundary.
fn sailing_east(seed: u64) -> (Net, usize) {
    welcomed(2, seed, 0.0, 1.0)
}

fn ship(net: &Net, p: usize) -> u32 {
    net.players[p].ship.expect("a ship")
}

/// The player's ship, once the grid settles, is owned and simulated by cell 1 at `epoch`,
/// and the player steers it there.
fn landed_on_cell_1(net: &mut Net, p: usize, epoch: u64) {
    let s = ship(net, p);
    run_until(net, 20_000, "the player follows its ship", |n| {
        n.cell_of(s) == Some(1) && n.players[p].at.is_some_and(|(c, ..)| c == 1) && n.players[p].ship == Some(s)
    });
    net.settle(10_000);
    assert_eq!(net.cell_of(s), Some(1));
    assert_eq!(net.stored_epoch(1, s), Some(epoch), "epoch on cell 1");
    assert!(!net.nodes[0].store.ships.contains_key(&s), "cell 0 still stores ship {s}");
    assert_eq!(net.nodes[1].store.ships[&s].status, ShipStatus::Owned);
}

#[test]
fn a_ship_crosses_and_its_player_follows() {
    let (mut net, p) = sailing_east(1);
    landed_on_cell_1(&mut net, p, 1);
    assert_eq!(net.players[p].migrations, 1);
    assert_eq!(net.players[p].welcomes, 2, "welcomed by both cells");
    assert!(net.players[p].snapshots > 20);
}

#[test]
fn destination_killed_before_its_ack_keeps_the_ship() {
    let (mut net, p) = sailing_east(2);
    net.nodes[1].trap = Some(Trap::CrashAfterAcceptCommit);
    run_until(&mut net, 20_000, "the destination dies", |n| !n.alive(1));
    // The destination's store holds the ship; the source's says outgoing: one owner.
    let s = ship(&net, p);
    assert_eq!(net.nodes[1].store.ships[&s].status, ShipStatus::Owned);
    assert!(matches!(net.nodes[0].store.ships.get(&s).map(|x| x.status), Some(ShipStatus::Outgoing { .. }) | None));
    net.run_ms(3_000); // the source's offer times out; it cannot ask a dead cell
    assert_eq!(net.nodes[0].core.as_ref().unwrap().transfers_in_flight(), 1);
    assert_eq!(net.cell_of(s), None, "simulated by nobody until the transfer resolves");
    net.start(1);
    landed_on_cell_1(&mut net, p, 1);
}

#[test]
fn destination_killed_before_persisting_gives_the_ship_back_then_takes_it() {
    let (mut net, p) = sailing_east(3);
    net.nodes[1].trap = Some(Trap::CrashOnOffer);
    run_until(&mut net, 20_000, "the destination dies", |n| !n.alive(1));
    net.run_ms(1_000);
    net.start(1);
    // The destination never had it: the resolve aborts that transfer for good, the source
    // takes the ship back and offers it again under a new id.
    landed_on_cell_1(&mut net, p, 2);
    let incoming = &net.nodes[1].store.incoming;
    assert_eq!(incoming.values().filter(|i| matches!(i, Incoming::Accepted { .. })).count(), 1, "{incoming:?}");
    // The aborted transfer is below the source's floor now: forgotten, and refused forever.
    assert!(!incoming.values().any(|i| *i == Incoming::Aborted), "{incoming:?}");
    assert!(net.nodes[1].store.floors[&net.nodes[0].id] >= 1);
}

#[test]
fn source_killed_just_after_sending_resolves_on_restart() {
    let (mut net, p) = sailing_east(4);
    net.nodes[0].trap = Some(Trap::CrashAfterOfferSent);
    run_until(&mut net, 20_000, "the source dies", |n| !n.alive(0));
    let s = ship(&net, p);
    run_until(&mut net, 5_000, "the destination accepts", |n| n.cell_of(s) == Some(1));
    net.run_ms(1_000);
    net.start(0);
    // The player comes back to the source with its token: the source is still resolving,
    // then hands it on to the ship's new owner.
    net.connect(p, 0);
    landed_on_cell_1(&mut net, p, 1);
    assert_eq!(net.players[p].migrations, 1, "sent on by the restarted source");
}

#[test]
fn a_cut_link_in_the_middle_of_a_transfer_resolves_to_one_owner() {
    let (mut net, p) = sailing_east(5);
    net.nodes[1].trap = Some(Trap::CutRepliesOnOffer);
    let s = ship(&net, p);
    run_until(&mut net, 20_000, "the destination accepts", |n| n.cell_of(s) == Some(1));
    net.run_ms(4_000);
    // The answer cannot come back: the source neither commits nor takes the ship back.
    assert_eq!(net.nodes[0].core.as_ref().unwrap().transfers_in_flight(), 1);
    assert_eq!(net.players[p].migrations, 0);
    net.cut.clear();
    net.refresh_links();
    landed_on_cell_1(&mut net, p, 1);
}

#[test]
fn an_offer_the_link_never_sent_is_reclaimed_at_once() {
    let (mut net, p) = sailing_east(6);
    net.nodes[0].trap = Some(Trap::CutOnOfferSent);
    let s = ship(&net, p);
    run_until(&mut net, 20_000, "the offer is due", |n| n.nodes[0].trap.is_none());
    // Never sent, so never received: the ship is back in two ticks, not after a resolve.
    net.run_ms(300);
    assert_eq!(net.cell_of(s), Some(0), "not reclaimed at once");
    assert_eq!(net.nodes[0].core.as_ref().unwrap().transfers_in_flight(), 0);
    // It keeps sailing on the source, past the boundary, until the link is back.
    let x0 = net.x_of(s).unwrap();
    net.run_ms(2_000);
    assert!(net.x_of(s).unwrap() > x0 + 1.0, "frozen at {x0}");
    net.cut.clear();
    net.refresh_links();
    landed_on_cell_1(&mut net, p, 2);
}

#[test]
fn a_dead_neighbour_does_not_stop_handoffs_to_a_live_one() {
    // Cells 0, 1, 2 in a row; cell 2 is dead. A player in cell 1 sails east towards it, one
    // in cell 0 sails east into cell 1.
    let mut net = Net::new(3, 7);
    net.crash(2);
    net.run_ms(500);
    let towards_dead = net.join(1, 0.0, 1.0);
    let towards_live = net.join(0, 0.0, 1.0);
    run_until(&mut net, 2_000, "welcomes", |n| n.players.iter().all(|p| p.ship.is_some()));
    let (a, b) = (ship(&net, towards_dead), ship(&net, towards_live));
    run_until(&mut net, 20_000, "the handoff to the live neighbour", |n| n.cell_of(b) == Some(1));
    let boundary = 2.0 * harness::CELL_M;
    run_until(&mut net, 20_000, "past the dead cell's boundary", |n| n.x_of(a).unwrap() > boundary + 3.0);
    assert_eq!(net.cell_of(a), Some(1), "still sailing on its own cell");
    let x = net.x_of(a).unwrap();
    net.run_ms(1_000);
    assert!(net.x_of(a).unwrap() > x + 0.5, "the ship bound for the dead cell froze");
    assert_eq!(net.players[towards_live].migrations, 1);
    // The dead cell comes back: the waiting ship goes on to it.
    net.start(2);
    run_until(&mut net, 10_000, "the handoff to the revived cell", |n| n.cell_of(a) == Some(2));
    net.settle(10_000);
}

#[test]
fn a_cell_killed_restores_its_ships_and_players_resume() {
    let (mut net, p) = welcomed(2, 8, 0.3, 1.0);
    net.run_ms(3_000);
    let s = ship(&net, p);
    net.crash(0);
    let stored = net.nodes[0].store.ships[&s].record.time_us;
    let lost_s = (net.now.as_micros() - stored) as f64 / 1e6;
    assert!(lost_s < 0.35, "the store was {lost_s} s behind at the crash (saves every 0.2 s)");
    net.run_ms(500);
    net.start(0);
    net.connect(p, 0);
    run_until(&mut net, 2_000, "welcomed back", |n| n.players[p].welcomes == 2);
    assert_eq!(net.players[p].ship, Some(s), "resumed its ship");
    assert_eq!(net.cell_of(s), Some(0));
}

#[test]
fn ids_are_never_issued_twice_even_when_a_cell_dies_right_after_a_spawn() {
    let mut net = Net::new(1, 9);
    net.run_ms(500);
    for round in 0..5 {
        let p = net.join(0, 0.0, 0.0);
        // Die in the same tick as the spawn, before its batch commits.
        run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
        net.crash(0);
        net.run_ms(50);
        net.start(0);
        net.run_ms(300 + 100 * round);
    }
    // `check` ran after every step: no id came back.
    let ids: Vec<u32> = net.players.iter().filter_map(|p| p.ship).collect();
    let unique: std::collections::BTreeSet<_> = ids.iter().collect();
    assert_eq!(unique.len(), ids.len(), "{ids:?}");
}

mod properties {
    use proptest::prelude::*;

    use super::harness::{Net, Trap};

    /// One step of a schedule.
    #[derive(Debug, Clone)]
    enum Action {
        Join { cell: usize, helm: f32, sail: f32 },
        Steer { player: usize, helm: f32 },
        Leave { player: usize },
        Rejoin { player: usize, cell: usize },
        Crash { cell: usize },
        Restart { cell: usize },
        Cut { a: usize, b: usize },
        Heal,
        Trap { cell: usize, trap: Trap },
    }

    fn trap() -> impl Strategy<Value = Trap> {
        prop_oneof![
            Just(Trap::CrashOnOffer),
            Just(Trap::CrashAfterAcceptCommit),
            Just(Trap::CrashAfterOfferSent),
            Just(Trap::CutRepliesOnOffer),
            Just(Trap::CutOnOfferSent),
        ]
    }

    fn action() -> impl Strategy<Value = Action> {
        prop_oneof![
            4 => (0..3usize, -0.6f32..0.6, 0.5f32..1.0).prop_map(|(cell, helm, sail)| Action::Join { cell, helm, sail }),
            3 => (0..8usize, -1.0f32..1.0).prop_map(|(player, helm)| Action::Steer { player, helm }),
            1 => (0..8usize).prop_map(|player| Action::Leave { player }),
            1 => (0..8usize, 0..3usize).prop_map(|(player, cell)| Action::Rejoin { player, cell }),
            2 => (0..3usize).prop_map(|cell| Action::Crash { cell }),
            2 => (0..3usize).prop_map(|cell| Action::Restart { cell }),
            2 => (0..3usize, 0..3usize).prop_map(|(a, b)| Action::Cut { a, b }),
            1 => Just(Action::Heal),
            3 => (0..3usize, trap()).prop_map(|(cell, trap)| Action::Trap { cell, trap }),
        ]
    }

    fn apply(net: &mut Net, a: &Action) {
        let cells = net.nodes.len();
        let players = net.players.len();
        match *a {
            Action::Join { cell, helm, sail } => {
                net.join(cell % cells, helm, sail);
            }
            Action::Steer { player, helm } if players > 0 => net.players[player % players].helm = helm,
            Action::Leave { player } if players > 0 => net.leave(player % players),
            Action::Rejoin { player, cell } if players > 0 => {
                let p = player % players;
                if net.players[p].at.is_none() {
                    net.connect(p, cell % cells);
                }
            }
            Action::Crash { cell } => net.crash(cell % cells),
            Action::Restart { cell } if !net.alive(cell % cells) => net.start(cell % cells),
            Action::Cut { a, b } => {
                net.cut.insert((a % cells, b % cells));
                net.refresh_links();
            }
            Action::Heal => {
                net.cut.clear();
                net.refresh_links();
            }
            Action::Trap { cell, trap } => net.nodes[cell % cells].trap = Some(trap),
            _ => {}
        }
    }

    /// CI runs 1,000 schedules (PROPTEST_CASES overrides).
    fn cases() -> u32 {
        std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(1000)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(), max_shrink_iters: 200, ..ProptestConfig::default() })]

        /// Over random interleavings of joins, crossings, crashes at any point of the protocol
        /// and cut links: every ship has exactly one owner at every step, no ship is simulated
        /// twice, no id is issued twice (all checked by the harness after every event), and
        /// once the grid heals and settles, every ship that was ever stored is simulated by
        /// exactly one cell: none is lost, none is duplicated.
        #[test]
        fn ownership_survives_any_schedule(
            seed in any::<u64>(),
            cols in 2u32..=3,
            schedule in prop::collection::vec((action(), 50i64..2_500), 4..24),
        ) {
            let mut net = Net::new(cols, seed);
            net.run_ms(300);
            for (a, wait) in &schedule {
                apply(&mut net, a);
                net.run_ms(*wait);
            }
            net.settle(60_000);
            let simulated = net.simulated();
            for id in &net.durable_ever {
                prop_assert_eq!(simulated.get(id).map_or(0, Vec::len), 1, "ship {} lost or doubled: {:?}", id, simulated);
            }
            for (id, cells) in net.durable_owners() {
                prop_assert_eq!(Some(cells[0]), net.cell_of(id), "ship {} is stored at one cell, simulated at another", id);
            }
        }
    }
}

/// A ship handed on releases only its own player's session on the source. The migrating
/// player keeps its source connection open a while, as a real client does until it hangs
/// up: the source sends it nothing more (no snapshot, no event). A second player on the
/// same cell, at rest, plays on and is served its snapshots.
#[test]
fn a_handoff_releases_only_the_migrating_players_session() {
    let mut net = Net::new(2, 11);
    net.run_ms(500);
    let leaving = net.join(0, 0.0, 1.0);
    net.players[leaving].linger = true;
    let staying = net.join(0, 0.0, 0.0);
    run_until(&mut net, 2_000, "welcomes", |n| n.players.iter().all(|p| p.ship.is_some()));
    run_until(&mut net, 20_000, "the handoff", |n| n.players[leaving].migrations == 1);
    assert!(net.players[leaving].lingering.is_some(), "the source's connection is still open");
    let before = net.players[staying].snapshots;
    net.run_ms(2_000);
    assert_eq!(net.players[leaving].after_migrate, 0, "the source went on serving a player it handed on");
    assert_eq!(net.players[staying].at.map(|a| a.0), Some(0), "the staying player left cell 0");
    // 20 snapshots in 2 s at 10 Hz.
    let served = net.players[staying].snapshots - before;
    assert!(served >= 15, "the staying player was served {served} snapshots in 2 s after the handoff");
    net.hang_up_source(leaving);
    landed_on_cell_1(&mut net, leaving, 1);
}

/// A ship whose player does not follow it arrives with nobody steering it: the destination
/// keeps it for the scene's grace (60 s, from its arrival), as it keeps a ship whose player
/// hung up, and then takes it out of the world and its store.
#[test]
fn a_ship_whose_player_does_not_follow_is_kept_for_the_grace_then_removed() {
    let (mut net, p) = sailing_east(12);
    net.players[p].follows = false;
    let s = ship(&net, p);
    run_until(&mut net, 20_000, "the handoff", |n| n.cell_of(s) == Some(1) && n.players[p].migrations == 1);
    assert!(net.players[p].at.is_none(), "the player connected somewhere");
    net.run_ms(55_000);
    assert_eq!(net.cell_of(s), Some(1), "removed before its grace was over");
    net.run_ms(10_000);
    assert_eq!(net.cell_of(s), None, "kept past its grace of 60 s");
    assert!(!net.nodes[1].store.ships.contains_key(&s), "still stored by cell 1");
}

/// A player who says Hello before the cell's first lease of ship ids is committed waits
/// for it and is welcomed; a cell whose whole range of ids is used refuses a new player at
/// once, saying so, and does not keep it waiting.
#[test]
fn a_join_waits_for_the_lease_and_is_refused_only_when_every_id_is_used() {
    let mut net = Net::new(1, 13);
    // Started again on an empty store with slow commits: the first lease takes 300 ms or
    // more, and the Hello is taken at the first tick, within 100 ms.
    net.crash(0);
    net.nodes[0].store = StoredState::default();
    net.faults.commit_us = (300_000, 400_000);
    net.start(0);
    let early = net.join(0, 0.0, 0.0);
    net.run_ms(200);
    assert_eq!(net.players[early].refusals, 0, "refused while its cell's lease was being committed");
    assert!(net.players[early].ship.is_none(), "welcomed before any id was committed");
    run_until(&mut net, 2_000, "the welcome once the lease commits", |n| n.players[early].ship.is_some());
    // Every id of cell 0's range used: as if committed to its end.
    net.crash(0);
    net.nodes[0].store.meta.ship_ids_end = Some(1 << SHIP_ID_BITS);
    net.faults = Default::default();
    net.start(0);
    net.run_ms(500);
    let late = net.join(0, 0.0, 0.0);
    run_until(&mut net, 1_000, "the refusal", |n| n.players[late].refusals == 1);
    assert!(net.players[late].ship.is_none());
}

/// A player who hangs up while its ship is offered to a neighbour (out of the source's
/// world by then) leaves nothing kept behind on the source: with its address already at
/// its cap of kept ships, every one of them stays.
#[test]
fn a_player_who_hangs_up_during_its_handoff_leaves_nothing_kept_behind() {
    let mut net = Net::new(2, 14);
    net.run_ms(500);
    // The crossing player first: spawns go 30 m further back from the boundary each.
    let crossing = net.join(0, 0.0, 0.0);
    // Every player here is one address, which holds at most 16 connections: 15 now and
    // one after they hang up, each played past MIN_PLAY_US so that its ship is kept.
    let mut kept: Vec<usize> = (0..MAX_KEPT_PER_ADDRESS - 1).map(|_| net.join(0, 0.0, 0.0)).collect();
    run_until(&mut net, 2_000, "welcomes", |n| n.players.iter().all(|p| p.ship.is_some()));
    net.run_ms(6_000);
    kept.iter().for_each(|&p| net.leave(p));
    kept.push(net.join(0, 0.0, 0.0));
    run_until(&mut net, 2_000, "the last welcome", |n| n.players.iter().all(|p| p.ship.is_some()));
    net.run_ms(6_000);
    net.leave(*kept.last().expect("a player"));
    net.run_ms(500);
    let kept_ships: Vec<u32> = kept.iter().map(|&p| ship(&net, p)).collect();
    assert_eq!(kept_ships.iter().filter(|&&s| net.cell_of(s) == Some(0)).count(), MAX_KEPT_PER_ADDRESS, "kept");
    // Hangs up in the first millisecond its ship is offered on.
    let s = ship(&net, crossing);
    net.players[crossing].sail = 1.0;
    let mut waited = 0;
    while !net.nodes[0].core.as_ref().is_some_and(|c| c.outgoing_ships().contains(&s)) {
        assert!(waited < 30_000, "not offered within 30 s");
        net.run_ms(1);
        waited += 1;
    }
    net.leave(crossing);
    run_until(&mut net, 5_000, "the handoff", |n| n.cell_of(s) == Some(1));
    net.run_ms(1_000);
    let left: Vec<u32> = kept_ships.iter().copied().filter(|&k| net.cell_of(k) != Some(0)).collect();
    assert!(left.is_empty(), "kept ships removed after a departure whose ship had left: {left:?}");
}

/// A scene's ship (no player, no resume token) that sails into a neighbour stays there:
/// the disconnect rule's grace is for ships a player may come back for, not for the world's
/// own ships.
#[test]
fn a_scene_ship_that_crosses_is_not_kept_for_a_player() {
    let scene = format!(
        "{}\n[[ship_classes]]\nname = \"sloop\"\nlength_m = 20.0\nbeam_m = 6.0\ndraft_m = 2.0\nmass_kg = 100000.0\n\
         layout = {{ kind = \"grid\", along = 4, across = 2 }}\n\n[[ships]]\nclass = \"sloop\"\nx_m = 54.0\ny_m = 0.0\nsail = 0.3\n",
        harness::SCENE
    );
    let mut net = Net::with_scene(2, 15, &scene);
    net.run_ms(1_000);
    let ids: Vec<u32> = net.nodes[0].core.as_ref().expect("cell 0").sim().ships().iter().map(|e| e.id).collect();
    let [s] = ids[..] else { panic!("the scene's one ship on cell 0: {ids:?}") };
    run_until(&mut net, 30_000, "the scene ship's handoff", |n| n.cell_of(s) == Some(1));
    net.run_ms(65_000);
    assert_eq!(net.cell_of(s), Some(1), "the scene's ship was removed after the players' grace");
}

/// A cell restarted from its store keeps a player's ship for the scene's grace (60 s) from
/// the restart, as if its player had just hung up; nobody resumes it, so it is then taken
/// out of the world and the store.
#[test]
fn a_restored_ship_whose_player_does_not_come_back_is_removed_after_the_grace() {
    let (mut net, p) = welcomed(1, 16, 0.3, 1.0);
    net.run_ms(6_000);
    let s = ship(&net, p);
    net.crash(0);
    net.run_ms(500);
    net.start(0);
    net.run_ms(55_000);
    assert_eq!(net.cell_of(s), Some(0), "removed before its grace was over");
    net.run_ms(10_000);
    assert_eq!(net.cell_of(s), None, "kept past its grace of 60 s");
    assert!(!net.nodes[0].store.ships.contains_key(&s), "still stored");
}

/// Cell 1 of a 2 x 1 grid, taken out of the harness and driven by hand, and the record of
/// cell 0's player's ship as if it had sailed 10 m east, into cell 1 past the hysteresis
/// band.
struct ByHand {
    core: Server,
    now: WorldTime,
    west: CellId,
    record: ShipRecord,
}

impl ByHand {
    fn new(seed: u64) -> ByHand {
        let (mut net, p) = welcomed(2, seed, 0.0, 0.0);
        net.run_ms(1_000);
        let s = ship(&net, p);
        let ships = net.nodes[0].core.as_ref().expect("cell 0").sim().ships();
        let mut record = ShipRecord::of(ships.iter().find(|e| e.id == s).expect("the ship"), 1, None);
        shift_x(&mut record, 10.0);
        let core = net.nodes[1].core.take().expect("cell 1");
        assert_eq!(core.cell_id(), Some(net.nodes[1].id));
        assert!(core.is_durable(), "cell 1 waits for its store");
        ByHand { core, now: net.now, west: net.nodes[0].id, record }
    }

    /// An offer of the record, or of the same ship under another id.
    fn offer(&self, transfer: TransferId, ship: u32, resolved_below: u64) -> LinkMessage {
        let mut record = self.record.clone();
        record.id = ship;
        LinkMessage::Offer { transfer, record: Box::new(record), resolved_below }
    }

    fn say(&mut self, from: CellId, message: LinkMessage) {
        self.core.handle(self.now, Input::Link { from, message });
    }

    fn drain(&mut self) -> Vec<Output> {
        std::iter::from_fn(|| self.core.poll_output()).collect()
    }

    /// Runs the next tick; its outputs.
    fn tick(&mut self) -> Vec<Output> {
        self.now = self.core.poll_timeout().expect("the next tick");
        self.core.handle(self.now, Input::Timeout);
        self.drain()
    }

    /// Runs the next tick and commits its batches at once; every output and the writes.
    fn step(&mut self) -> (Vec<Output>, Vec<StoreOp>) {
        let mut out = self.tick();
        let mut ops = Vec::new();
        for b in batches(&out) {
            ops.extend(b.ops);
            self.core.handle(self.now, Input::Committed { batch: b.id });
            out.extend(self.drain());
        }
        (out, ops)
    }

    /// What was said to the west neighbour (and to no one else).
    fn answers(&self, out: &[Output]) -> Vec<LinkMessage> {
        let mut said = Vec::new();
        for o in out {
            if let Output::Link { to, message } = o {
                assert_eq!(*to, self.west, "a message to another cell: {message:?}");
                said.push(message.clone());
            }
        }
        said
    }
}

fn batches(out: &[Output]) -> Vec<Batch> {
    out.iter().filter_map(|o| if let Output::Persist(b) = o { Some(b.clone()) } else { None }).collect()
}

/// The writes of the transfer protocol (the ships' saves left out).
fn protocol_ops(ops: &[StoreOp]) -> Vec<StoreOp> {
    ops.iter().filter(|op| !matches!(op, StoreOp::PutShip(_) | StoreOp::PutMeta(_))).cloned().collect()
}

/// A destination's answer waits for exactly the writes decided before it: a refusal that
/// writes nothing leaves at the tick that decides it, an acceptance only once the batch that
/// holds the ship commits (and not on a commit of a batch the core never made), and the
/// answer to a replayed offer, which writes nothing, at once again.
#[test]
fn a_cells_answers_wait_only_for_the_writes_they_follow() {
    let mut h = ByHand::new(17);
    let (w, s) = (h.west, h.record.id);
    // An offer that claims another cell's transfer: refused at its tick, with no write.
    h.say(w, h.offer(TransferId::new(1, 0), s, 0));
    let out = h.tick();
    assert!(batches(&out).is_empty(), "{out:?}");
    assert!(
        matches!(&h.answers(&out)[..], [LinkMessage::Refused { reason, .. }] if reason == "not your transfer"),
        "{out:?}"
    );

    // A real offer: its acceptance waits for the batch that holds the ship.
    let t = TransferId::new(0, 0);
    h.say(w, h.offer(t, s, 0));
    let out = h.tick();
    let [b] = &batches(&out)[..] else { panic!("one batch: {out:?}") };
    assert!(h.answers(&out).is_empty(), "answered before its batch committed: {out:?}");
    h.core.handle(h.now, Input::Committed { batch: BatchId(b.id.0 + 1) });
    assert_eq!(h.core.poll_output(), None, "released by the commit of a batch never made");
    assert!(!h.core.is_durable());
    h.core.handle(h.now, Input::Committed { batch: b.id });
    let out = h.drain();
    assert_eq!(h.answers(&out), vec![LinkMessage::Accepted { transfer: t }]);
    assert!(h.core.is_durable());

    // The same offer again (its answer lost): accepted at its tick, with nothing to wait for.
    h.say(w, h.offer(t, s, 0));
    let out = h.tick();
    assert_eq!(h.answers(&out), vec![LinkMessage::Accepted { transfer: t }], "{out:?}");
}

/// A destination answers each offer and question by what it holds: a ship already here and
/// an aborted transfer are refused; a question about a transfer it never saw aborts that
/// transfer durably before it answers; a source's floor forgets the records below it, never
/// goes down, and an offer below it is refused and a question below it ignored; a cell
/// outside the grid, or a question about another cell's transfer, gets nothing.
#[test]
fn a_destination_answers_by_its_records_and_forgets_below_the_floor() {
    let mut h = ByHand::new(19);
    let (w, s) = (h.west, h.record.id);
    let t = |seq| TransferId::new(0, seq);
    let accepted = |ship| Incoming::Accepted { ship, epoch: 1, from: w };

    h.say(w, h.offer(t(0), s, 0));
    let (out, ops) = h.step();
    assert_eq!(h.answers(&out), vec![LinkMessage::Accepted { transfer: t(0) }]);
    assert_eq!(protocol_ops(&ops), vec![StoreOp::PutIncoming(t(0), accepted(s))]);

    // The same ship under another transfer: it is here already.
    h.say(w, h.offer(t(1), s, 0));
    let (out, ops) = h.step();
    let reason = format!("ship {s} is already here");
    assert_eq!(h.answers(&out), vec![LinkMessage::Refused { transfer: t(1), reason }]);
    assert_eq!(protocol_ops(&ops), vec![]);

    // A question about a transfer never offered: aborted, durably, then answered.
    h.say(w, LinkMessage::Resolve { transfer: t(2), resolved_below: 0 });
    let out = h.tick();
    assert_eq!(h.answers(&out), vec![], "answered before the abort was committed");
    let ops: Vec<StoreOp> = batches(&out).into_iter().flat_map(|b| b.ops).collect();
    assert_eq!(protocol_ops(&ops), vec![StoreOp::PutIncoming(t(2), Incoming::Aborted)]);
    for b in batches(&out) {
        h.core.handle(h.now, Input::Committed { batch: b.id });
    }
    let out = h.drain();
    assert_eq!(h.answers(&out), vec![LinkMessage::Resolved { transfer: t(2), held: false }]);
    // Its offer, late: refused for ever.
    h.say(w, h.offer(t(2), s + 1, 0));
    let (out, ops) = h.step();
    let reason = format!("transfer {} was aborted", t(2));
    assert_eq!(h.answers(&out), vec![LinkMessage::Refused { transfer: t(2), reason }]);
    assert_eq!(protocol_ops(&ops), vec![]);
    // A question about the accepted one.
    h.say(w, LinkMessage::Resolve { transfer: t(0), resolved_below: 0 });
    let (out, _) = h.step();
    assert_eq!(h.answers(&out), vec![LinkMessage::Resolved { transfer: t(0), held: true }]);

    // The source says everything below 3 is resolved: the records below go.
    h.say(w, h.offer(t(3), s + 1, 3));
    let (out, ops) = h.step();
    assert_eq!(h.answers(&out), vec![LinkMessage::Accepted { transfer: t(3) }]);
    assert_eq!(
        protocol_ops(&ops),
        vec![
            StoreOp::PutFloor(w, 3),
            StoreOp::DeleteIncoming(t(0)),
            StoreOp::DeleteIncoming(t(2)),
            StoreOp::PutIncoming(t(3), accepted(s + 1)),
        ]
    );
    // A lower floor later changes nothing.
    h.say(w, h.offer(t(4), s + 2, 1));
    let (out, ops) = h.step();
    assert_eq!(h.answers(&out), vec![LinkMessage::Accepted { transfer: t(4) }]);
    assert_eq!(protocol_ops(&ops), vec![StoreOp::PutIncoming(t(4), accepted(s + 2))]);
    // Below the floor: an offer refused, a question ignored.
    h.say(w, h.offer(t(1), s + 3, 0));
    let (out, ops) = h.step();
    let reason = "a resolved transfer".to_string();
    assert_eq!(h.answers(&out), vec![LinkMessage::Refused { transfer: t(1), reason }]);
    assert_eq!(protocol_ops(&ops), vec![]);
    h.say(w, LinkMessage::Resolve { transfer: t(2), resolved_below: 0 });
    let (out, ops) = h.step();
    assert_eq!((h.answers(&out), protocol_ops(&ops)), (vec![], vec![]), "a question below the floor answered");

    // A cell outside the grid, and a question about another cell's transfer: nothing.
    h.say(CellId { x: 7, y: 0 }, LinkMessage::Resolve { transfer: t(9), resolved_below: 0 });
    h.say(w, LinkMessage::Resolve { transfer: TransferId::new(1, 9), resolved_below: 0 });
    let (out, ops) = h.step();
    assert_eq!((h.answers(&out), protocol_ops(&ops)), (vec![], vec![]));
    let here: Vec<u32> = h.core.sim().ships().iter().map(|e| e.id).collect();
    assert_eq!(here, vec![s, s + 1, s + 2]);
}

/// A cell asks its store for more ship ids as its players use them, whether or not it needs
/// transfer ids at the same time: two blocks' worth of players, one after another, are all
/// welcomed.
#[test]
fn a_cell_renews_its_lease_of_ship_ids_as_players_use_them() {
    let mut net = Net::new(1, 18);
    net.run_ms(500);
    let joins = 2 * LEASE_BLOCK as usize + 8;
    for k in 0..joins {
        let p = net.join(0, 0.0, 0.0);
        run_until(&mut net, 2_000, &format!("welcome {k}"), |n| n.players[p].ship.is_some());
        net.leave(p);
    }
    let end = net.nodes[0].store.meta.ship_ids_end.expect("a lease");
    assert!(end as usize > joins, "{joins} ids used, {end} committed");
}

/// Players whose ships were handed on while they were away, and who come back to the source
/// with their tokens, are sent on to their ships' new cell and resume them there (the first
/// one's entry outlives the second handoff); after a minute (`FORWARD_FOR_US`) the source no
/// longer knows the tokens, and the players are new ones.
#[test]
fn players_who_come_back_to_the_source_are_sent_on_to_their_ships_for_a_minute() {
    for (seed, away_ms) in [(20, 2_000), (21, 61_000)] {
        let mut net = Net::new(2, seed);
        net.run_ms(500);
        let ps = [net.join(0, 0.0, 1.0), net.join(0, 0.0, 1.0)];
        run_until(&mut net, 2_000, "welcomes", |n| ps.iter().all(|&p| n.players[p].ship.is_some()));
        let ships = ps.map(|p| ship(&net, p));
        for p in ps {
            net.players[p].follows = false;
        }
        run_until(&mut net, 30_000, "both handoffs", |n| {
            ps.iter().zip(ships).all(|(&p, s)| n.cell_of(s) == Some(1) && n.players[p].migrations == 1)
        });
        net.run_ms(away_ms);
        for p in ps {
            net.players[p].follows = true;
            net.connect(p, 0);
        }
        run_until(&mut net, 2_000, "welcomes", |n| ps.iter().all(|&p| n.players[p].welcomes == 2));
        for (p, s) in ps.into_iter().zip(ships) {
            let (on, player) = (net.players[p].at.map(|(c, ..)| c), &net.players[p]);
            if away_ms < 60_000 {
                assert_eq!(player.migrations, 2, "player {p} not sent on by the source");
                assert_eq!((on, player.ship), (Some(1), Some(s)), "player {p} not on its ship on cell 1");
            } else {
                assert_eq!(player.migrations, 1, "player {p} sent on after {away_ms} ms");
                assert_eq!(on, Some(0));
                assert_ne!(player.ship, Some(s), "a ship past its grace resumed");
            }
        }
    }
}

/// A cell saves every ship it simulates once per save interval (200 ms here: every other
/// tick), not every tick and not never.
#[test]
fn a_cell_saves_its_ships_once_per_save_interval() {
    let mut h = ByHand::new(24);
    let (w, s) = (h.west, h.record.id);
    h.say(w, h.offer(TransferId::new(0, 0), s, 0));
    h.step();
    let saves: usize = (0..20)
        .map(|_| {
            let (_, ops) = h.step();
            ops.iter().filter(|op| matches!(op, StoreOp::PutShip(r) if r.record.id == s)).count()
        })
        .sum();
    assert_eq!(saves, 10, "saves of ship {s} in 2 s");
}

/// A destination forgets a source's transfers once the source says they are resolved: after
/// two ships have crossed one after the other, it holds the record of the second only, and
/// the floor below it.
#[test]
fn a_destination_forgets_a_sources_transfers_once_they_are_resolved() {
    let mut net = Net::new(2, 25);
    net.run_ms(500);
    let ps = [net.join(0, 0.0, 1.0), net.join(0, 0.0, 1.0)];
    run_until(&mut net, 2_000, "welcomes", |n| ps.iter().all(|&p| n.players[p].ship.is_some()));
    let ships = ps.map(|p| ship(&net, p));
    run_until(&mut net, 30_000, "both handoffs", |n| ships.iter().all(|&s| n.cell_of(s) == Some(1)));
    net.settle(10_000);
    let (west, store) = (net.nodes[0].id, &net.nodes[1].store);
    assert_eq!(store.floors.get(&west), Some(&1), "the floor cell 1 holds for cell 0");
    assert_eq!(store.incoming.keys().copied().collect::<Vec<_>>(), vec![TransferId::new(0, 1)]);
}

/// A cell's store keeps the last `LOG_KEEP` finished transfers. A cell restarted with a full
/// log and one transfer unresolved asks how it ended (never offered: the destination aborts
/// it), takes its ship back, and drops the oldest finished entry, and only that one.
#[test]
fn a_restarted_cell_keeps_its_log_of_finished_transfers_at_its_bound() {
    let (mut net, p) = welcomed(2, 22, 0.0, 0.0);
    net.run_ms(1_000);
    let s = ship(&net, p);
    net.crash(0);
    let east = net.nodes[1].id;
    let store = &mut net.nodes[0].store;
    let finished = LOG_KEEP as u64;
    for k in 0..finished {
        let log = OutgoingLog { ship: 1_000 + k as u32, epoch: 1, dest: east, outcome: Outcome::Committed };
        store.outgoing.insert(TransferId::new(0, k), log);
    }
    let open = TransferId::new(0, finished + 10);
    store.ships.get_mut(&s).expect("stored").status = ShipStatus::Outgoing { transfer: open, dest: east };
    store.outgoing.insert(open, OutgoingLog { ship: s, epoch: 1, dest: east, outcome: Outcome::Pending });
    store.meta.transfers_end = Some(finished + 64);
    net.start(0);
    run_until(&mut net, 5_000, "the ship taken back", |n| {
        n.cell_of(s) == Some(0) && n.nodes[0].core.as_ref().is_some_and(|c| c.transfers_in_flight() == 0)
    });
    net.settle(5_000);
    let kept: Vec<TransferId> = net.nodes[0].store.outgoing.keys().copied().collect();
    let expected: Vec<TransferId> = (1..finished).map(|k| TransferId::new(0, k)).chain([open]).collect();
    assert_eq!(kept, expected, "the log after the restart");
    assert_eq!(net.nodes[0].store.outgoing[&open].outcome, Outcome::Reclaimed);
}

/// A first start places the scene's ships each on the cell that holds it, and only there.
#[test]
fn each_cell_places_only_the_scene_ships_inside_it() {
    let sloop =
        "[[ship_classes]]\nname = \"sloop\"\nlength_m = 20.0\nbeam_m = 6.0\ndraft_m = 2.0\nmass_kg = 100000.0\n\
                 layout = { kind = \"grid\", along = 4, across = 2 }\n";
    let ships: String =
        [20.0, 95.0, 100.0].iter().map(|x| format!("[[ships]]\nclass = \"sloop\"\nx_m = {x}\ny_m = 0.0\n")).collect();
    let mut net = Net::with_scene(2, 23, &format!("{}\n{sloop}\n{ships}", harness::SCENE));
    run_until(&mut net, 1_000, "the scene's ships placed", |n| n.simulated().len() == 3);
    for (cell, xs) in [(0, vec![20.0]), (1, vec![95.0, 100.0])] {
        let sim = net.nodes[cell].core.as_ref().expect("a cell").sim();
        let mut here: Vec<f64> = sim.ships().iter().map(|e| e.ship.sail.x).collect();
        here.sort_by(f64::total_cmp);
        assert_eq!(here, xs, "the ships cell {cell} placed");
    }
    // Placed there, not handed there: no transfer, every ship at its first epoch.
    net.settle(5_000);
    for (cell, n) in [(0, 1), (1, 2)] {
        let store = &net.nodes[cell].store;
        assert!(store.outgoing.is_empty(), "cell {cell} handed ships on: {:?}", store.outgoing);
        assert_eq!(store.ships.len(), n, "cell {cell} stores {:?}", store.ships.keys());
        assert!(store.ships.values().all(|s| s.record.epoch == 0), "cell {cell}: {:?}", store.ships.keys());
    }
}

/// A first start places every scene ship inside the cell (here cell 1, whose ids do not start
/// at 0), however many, once their ids are committed: the cell asks for a lease of ship ids
/// that covers them all, more than one block of `LEASE_BLOCK`.
#[test]
fn a_cell_places_a_scene_of_more_ships_than_a_lease_block() {
    let sloop =
        "[[ship_classes]]\nname = \"sloop\"\nlength_m = 20.0\nbeam_m = 6.0\ndraft_m = 2.0\nmass_kg = 100000.0\n\
                 layout = { kind = \"grid\", along = 4, across = 2 }\n";
    let count = 100;
    assert!(count > LEASE_BLOCK as usize);
    let ships: String = (0..count)
        .map(|k| {
            format!("[[ships]]\nclass = \"sloop\"\nx_m = {}\ny_m = {}\n", 65 + 5 * (k % 10), -25 + 5 * (k / 10) as i64)
        })
        .collect();
    let mut net = Net::with_scene(2, 26, &format!("{}\n{sloop}\n{ships}", harness::SCENE));
    // A first start again, on an empty store whose commits take 300 ms or more: no ship is
    // placed before their ids are committed (a few ticks).
    net.crash(1);
    net.nodes[1].store = StoredState::default();
    net.faults.commit_us = (300_000, 400_000);
    net.start(1);
    net.run_ms(250);
    assert_eq!(net.simulated().len(), 0, "ships placed before their ids were committed");
    run_until(&mut net, 2_000, "the scene's ships placed", |n| n.simulated().len() == count);
}

/// A source's transfer timers, with cell 0 driven by hand after a restart that left one
/// transfer unresolved (its ship just inside cell 1): it asks at once and then every
/// `RESOLVE_RETRY_US`, to the microsecond; not while its link is down, and at once when the
/// link comes back; a report of an unsent offer does not take back a ship whose offer is not
/// the one waiting; a ship taken back waits `RETRY_AFTER_US` before it is offered again; and
/// an offer unanswered for `OFFER_TIMEOUT_US` from its commit is asked about at that instant.
#[test]
fn a_sources_questions_follow_its_link_and_its_deadlines() {
    let (mut net, p) = welcomed(3, 27, 0.0, 0.0);
    net.run_ms(1_000);
    let s = ship(&net, p);
    net.crash(0);
    let (east, far) = (net.nodes[1].id, net.nodes[2].id);
    let open = TransferId::new(0, 0);
    let stored = net.nodes[0].store.ships.get_mut(&s).expect("stored");
    stored.status = ShipStatus::Outgoing { transfer: open, dest: east };
    shift_x(&mut stored.record, 10.0);
    let log = OutgoingLog { ship: s, epoch: stored.record.epoch, dest: east, outcome: Outcome::Pending };
    net.nodes[0].store.outgoing.insert(open, log);
    net.nodes[0].store.meta.transfers_end = Some(64);
    let record = net.nodes[0].store.ships[&s].record.clone();
    net.start(0);
    let mut core = net.nodes[0].core.take().expect("cell 0");
    let mut now = WorldTime::from_micros(net.now.as_micros() + 37_000); // between two ticks
    let at = |t: WorldTime, us: i64| WorldTime::from_micros(t.as_micros() + us);
    // Every timeout for `us` from now: when each question about `t` was asked, and every
    // output. Batches commit at once, but for one that takes the ship out (the test commits it).
    let run = |core: &mut Server, now: &mut WorldTime, us: i64, t: TransferId| {
        let until = at(*now, us);
        let (mut asked, mut out) = (Vec::new(), Vec::new());
        while let Some(next) = core.poll_timeout().filter(|n| *n <= until) {
            *now = (*now).max(next);
            core.handle(*now, Input::Timeout);
            let mut i = 0;
            while let Some(o) = core.poll_output() {
                match &o {
                    Output::Link { to, message: LinkMessage::Resolve { transfer, .. } }
                        if *to == east && *transfer == t =>
                    {
                        asked.push(*now)
                    }
                    Output::Persist(b) if !b.ops.iter().any(|op| takes_out(op, s)) => {
                        core.handle(*now, Input::Committed { batch: b.id })
                    }
                    _ => {}
                }
                out.push(o);
                i += 1;
                assert!(i < 10_000, "a timeout that never stops giving outputs");
            }
        }
        *now = until;
        (asked, out)
    };
    let here = |core: &Server| core.sim().ships().iter().any(|e| e.id == s);

    // Restored unresolved with the link up: asked at once, then every 500 ms.
    let first = now;
    let (asked, _) = run(&mut core, &mut now, 1_200_000, open);
    assert_eq!(asked, vec![first, at(first, RESOLVE_RETRY_US), at(first, 2 * RESOLVE_RETRY_US)]);
    // The link down: no question, however long.
    core.handle(now, Input::LinkFailed { cell: east, unsent: vec![] });
    let (asked, _) = run(&mut core, &mut now, 2_000_000, open);
    assert_eq!(asked, vec![]);
    // A report that an offer of this transfer never left: it is not the one waiting (the
    // transfer is being resolved), so the ship stays out.
    let stale = LinkMessage::Offer { transfer: open, record: Box::new(record.clone()), resolved_below: 0 };
    core.handle(now, Input::LinkFailed { cell: east, unsent: vec![stale] });
    run(&mut core, &mut now, 300_000, open);
    assert!(!here(&core), "taken back on a stale report of an unsent offer");
    // The link back: asked at once.
    let back = at(now, 13_000);
    now = back;
    core.handle(now, Input::LinkUp { cell: east, client_cert: vec![1] });
    let (asked, _) = run(&mut core, &mut now, 100_000, open);
    assert_eq!(asked, vec![back], "not asked when the link came back");
    // Down again, and back before the next question is due: asked at once again.
    core.handle(now, Input::LinkFailed { cell: east, unsent: vec![] });
    let (asked, _) = run(&mut core, &mut now, 100_000, open);
    assert_eq!(asked, vec![]);
    let up = at(now, 7_000);
    now = up;
    core.handle(now, Input::LinkUp { cell: east, client_cert: vec![1] });
    let (asked, _) = run(&mut core, &mut now, 100_000, open);
    assert_eq!(asked, vec![up], "not asked when the link came back before the next question was due");

    // Not held: taken back at the next tick, and offered again only a second later.
    core.handle(now, Input::Link { from: east, message: LinkMessage::Resolved { transfer: open, held: false } });
    let (_, out) = run(&mut core, &mut now, 100_000, open);
    assert!(here(&core), "not taken back");
    let back_at = core.sim().time();
    let leaves = |out: &[Output]| {
        batches(out).into_iter().flat_map(|b| b.ops).find_map(|op| match op {
            StoreOp::PutShip(r) if r.record.id == s => match r.status {
                ShipStatus::Outgoing { transfer, .. } => Some(transfer),
                ShipStatus::Owned => None,
            },
            _ => None,
        })
    };
    assert_eq!(leaves(&out), None);
    let mut left = None;
    while left.is_none() {
        assert!(now.as_micros() < back_at.as_micros() + 3_000_000, "not offered again within 3 s");
        let (_, out) = run(&mut core, &mut now, 100_000, open);
        left = leaves(&out).map(|t| (t, core.sim().time(), out));
    }
    let (again, left_at, out) = left.expect("left");
    assert_eq!(
        left_at,
        at(back_at, RETRY_AFTER_US),
        "offered again after {:?}",
        left_at.as_micros() - back_at.as_micros()
    );
    assert!(!here(&core));
    // Answers while its record is being committed (no offer has left) are not believed.
    for message in every_answer(again) {
        core.handle(now, Input::Link { from: east, message });
    }
    let (_, early) = run(&mut core, &mut now, 100_000, again);
    assert_eq!(core.outgoing_ships(), vec![s], "an answer before the offer believed: {early:?}");
    assert!(!here(&core));
    assert!(!early.iter().any(|o| matches!(o, Output::Link { message: LinkMessage::Offer { .. }, .. })));
    // Its record commits between two ticks; the offer leaves then, and is asked about exactly
    // OFFER_TIMEOUT_US later.
    let committed = at(now, 41_000);
    now = committed;
    for b in batches(&out) {
        core.handle(now, Input::Committed { batch: b.id });
    }
    let offered: Vec<Output> = std::iter::from_fn(|| core.poll_output()).collect();
    assert!(
        offered.iter().any(|o| matches!(o, Output::Link { to, message: LinkMessage::Offer { transfer, .. } } if *to == east && *transfer == again)),
        "{offered:?}"
    );
    let (asked, _) = run(&mut core, &mut now, OFFER_TIMEOUT_US + 1, again);
    assert_eq!(asked, vec![at(committed, OFFER_TIMEOUT_US)]);
    // Answers from a cell that is not the destination are not believed.
    for message in every_answer(again) {
        core.handle(now, Input::Link { from: far, message });
    }
    let (_, out) = run(&mut core, &mut now, 100_000, again);
    assert_eq!(core.outgoing_ships(), vec![s], "another cell's answer believed: {out:?}");
    assert!(!here(&core));
    // The destination refuses: taken back at its next tick.
    core.handle(
        now,
        Input::Link { from: east, message: LinkMessage::Refused { transfer: again, reason: "no".into() } },
    );
    run(&mut core, &mut now, 100_000, again);
    assert!(here(&core), "not taken back when its destination refused it");
    assert!(core.outgoing_ships().is_empty());
}

/// Whether `op` writes `ship` as on its way out.
fn takes_out(op: &StoreOp, ship: u32) -> bool {
    matches!(op, StoreOp::PutShip(r) if r.record.id == ship && matches!(r.status, ShipStatus::Outgoing { .. }))
}

/// A ship that a destination is itself offering on (it arrived on the far side of the
/// boundary, in its source's cell) is refused if it is offered to it again meanwhile: it is
/// here, on its way out, and no second copy is taken.
#[test]
fn a_ship_on_its_way_out_is_refused_if_offered_again() {
    let mut h = ByHand::new(28);
    let (w, s) = (h.west, h.record.id);
    let back_west = |m: LinkMessage| match m {
        LinkMessage::Offer { transfer, mut record, resolved_below } => {
            shift_x(&mut record, -10.0);
            LinkMessage::Offer { transfer, record, resolved_below }
        }
        m => m,
    };
    h.say(w, back_west(h.offer(TransferId::new(0, 0), s, 0)));
    let (out, _) = h.step();
    assert_eq!(h.answers(&out)[0], LinkMessage::Accepted { transfer: TransferId::new(0, 0) });
    assert_eq!(h.core.outgoing_ships(), vec![s], "not offered back to cell 0");
    h.say(w, back_west(h.offer(TransferId::new(0, 1), s, 0)));
    let (out, _) = h.step();
    let reason = format!("ship {s} is already here");
    assert!(h.answers(&out).contains(&LinkMessage::Refused { transfer: TransferId::new(0, 1), reason }), "{out:?}");
    assert!(h.core.sim().ships().iter().all(|e| e.id != s), "a second copy taken");
}

/// Every answer a destination may give about `transfer`.
fn every_answer(transfer: TransferId) -> [LinkMessage; 4] {
    [
        LinkMessage::Accepted { transfer },
        LinkMessage::Resolved { transfer, held: true },
        LinkMessage::Refused { transfer, reason: "no".into() },
        LinkMessage::Resolved { transfer, held: false },
    ]
}

/// Moves a ship's record `dx` metres along x (its sailing state, spring and pose alike).
fn shift_x(record: &mut ShipRecord, dx: f64) {
    record.sail[0] += dx;
    record.spring_position[0] += dx;
    record.pose.position[0] += dx;
}
