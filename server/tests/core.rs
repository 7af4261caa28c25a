//! The server core in process: the grid's fault cases as deterministic twins of the
//! multi-process tests (each runs in milliseconds of CPU), and property tests over random
//! interleavings of crossings, crashes and cut links. See `harness` for the invariants that
//! every step of every run is checked against.

mod harness;

use harness::{Net, Trap};
use swell_server::core::ids::LEASE_BLOCK;
use swell_server::core::players::MAX_KEPT_PER_ADDRESS;
use swell_server::core::{
    BatchId, Incoming, Input, LinkMessage, Output, Server, ShipRecord, ShipStatus, StoredState, TransferId,
};
use swell_shared::grid::SHIP_ID_BITS;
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

/// A 2 x 1 grid with one player who sails straight east across the boundary.
fn sailing_east(seed: u64) -> (Net, usize) {
    let mut net = Net::new(2, seed);
    net.run_ms(500);
    let p = net.join(0, 0.0, 1.0);
    run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
    (net, p)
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
    let mut net = Net::new(2, 8);
    net.run_ms(500);
    let p = net.join(0, 0.3, 1.0);
    run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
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
    let mut net = Net::new(1, 16);
    net.run_ms(500);
    let p = net.join(0, 0.3, 1.0);
    run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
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

/// A destination's answer waits for exactly the writes decided before it: a refusal that
/// writes nothing leaves at the tick that decides it, an acceptance only once the batch that
/// holds the ship commits (and not on a commit of a batch the core never made), and the
/// answer to a replayed offer, which writes nothing, at once again.
#[test]
fn a_cells_answers_wait_only_for_the_writes_they_follow() {
    let mut net = Net::new(2, 17);
    net.run_ms(500);
    let p = net.join(0, 0.0, 0.0);
    run_until(&mut net, 2_000, "welcome", |n| n.players[p].ship.is_some());
    net.run_ms(1_000);
    let s = ship(&net, p);
    let ships = net.nodes[0].core.as_ref().expect("cell 0").sim().ships();
    let mut record = Box::new(ShipRecord::of(ships.iter().find(|e| e.id == s).expect("the ship"), 1, None));
    // Offered as if it had sailed 10 m east, into cell 1 past the hysteresis band.
    record.sail[0] += 10.0;
    record.spring_position[0] += 10.0;
    record.pose.position[0] += 10.0;
    // Cell 1, driven by hand from here: nothing of its own is waiting for its store.
    let mut core = net.nodes[1].core.take().expect("cell 1");
    assert_eq!(core.cell_id(), Some(net.nodes[1].id));
    assert!(core.is_durable());
    let (c0, mut now) = (net.nodes[0].id, net.now);
    let tick = |core: &mut Server, now: &mut WorldTime| -> Vec<Output> {
        *now = core.poll_timeout().expect("the next tick");
        core.handle(*now, Input::Timeout);
        std::iter::from_fn(|| core.poll_output()).collect()
    };
    let offer = |transfer| LinkMessage::Offer { transfer, record: record.clone(), resolved_below: 0 };
    let answers = |out: &[Output]| -> Vec<LinkMessage> {
        out.iter()
            .filter_map(|o| if let Output::Link { to, message } = o { Some((*to, message)) } else { None })
            .map(|(to, m)| {
                assert_eq!(to, c0, "an answer to the wrong cell");
                m.clone()
            })
            .collect()
    };
    let batches = |out: &[Output]| -> Vec<BatchId> {
        out.iter().filter_map(|o| if let Output::Persist(b) = o { Some(b.id) } else { None }).collect()
    };

    // An offer that claims another cell's transfer: refused at its tick, with no write.
    core.handle(now, Input::Link { from: c0, message: offer(TransferId::new(1, 0)) });
    let out = tick(&mut core, &mut now);
    assert!(batches(&out).is_empty(), "{out:?}");
    assert!(
        matches!(&answers(&out)[..], [LinkMessage::Refused { reason, .. }] if reason == "not your transfer"),
        "{out:?}"
    );

    // A real offer: its acceptance waits for the batch that holds the ship.
    let t = TransferId::new(0, 0);
    core.handle(now, Input::Link { from: c0, message: offer(t) });
    let out = tick(&mut core, &mut now);
    let [b] = batches(&out)[..] else { panic!("one batch: {out:?}") };
    assert!(answers(&out).is_empty(), "answered before its batch committed: {out:?}");
    core.handle(now, Input::Committed { batch: BatchId(b.0 + 1) });
    assert_eq!(core.poll_output(), None, "released by the commit of a batch never made");
    assert!(!core.is_durable());
    core.handle(now, Input::Committed { batch: b });
    let out: Vec<Output> = std::iter::from_fn(|| core.poll_output()).collect();
    assert_eq!(answers(&out), vec![LinkMessage::Accepted { transfer: t }]);
    assert!(core.is_durable());

    // The same offer again (its answer lost): accepted at its tick, with nothing to wait for.
    core.handle(now, Input::Link { from: c0, message: offer(t) });
    let out = tick(&mut core, &mut now);
    assert_eq!(answers(&out), vec![LinkMessage::Accepted { transfer: t }], "{out:?}");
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
