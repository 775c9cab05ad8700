//! The processes a fleet runs on this host, one field per role, and the slots the
//! supervisor walks them by (its own module, so that progress sampling reads them without
//! depending on the fleet's loop).

use crate::process::Supervised;

/// The running processes, one field per role; across hosts, only this host's.
pub(crate) struct Roles {
    pub(crate) router: Option<Supervised>,
    pub(crate) shards: Vec<Supervised>,
    pub(crate) learner: Option<Supervised>,
    pub(crate) evaluator: Option<Supervised>,
    /// Actor processes, with their ids in `actor_ids`.
    pub(crate) actors: Vec<Supervised>,
    pub(crate) actor_ids: Vec<u32>,
}

/// One process of [`Roles`], for the supervisor's walk over them.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Slot {
    Router,
    Shard(usize),
    Learner,
    Evaluator,
    Actor(usize),
}

impl Roles {
    pub(crate) fn all(&self) -> impl Iterator<Item = &Supervised> {
        self.router
            .iter()
            .chain(self.shards.iter())
            .chain(self.learner.iter())
            .chain(self.evaluator.iter())
            .chain(self.actors.iter())
    }

    pub(crate) fn slots(&self) -> Vec<Slot> {
        let mut v = Vec::new();
        v.extend(self.router.as_ref().map(|_| Slot::Router));
        v.extend((0..self.shards.len()).map(Slot::Shard));
        v.extend(self.learner.as_ref().map(|_| Slot::Learner));
        v.extend(self.evaluator.as_ref().map(|_| Slot::Evaluator));
        v.extend((0..self.actors.len()).map(Slot::Actor));
        v
    }

    pub(crate) fn get(&mut self, slot: Slot) -> &mut Supervised {
        match slot {
            Slot::Router => self.router.as_mut().expect("slot of a running role"),
            Slot::Shard(i) => &mut self.shards[i],
            Slot::Learner => self.learner.as_mut().expect("slot of a running role"),
            Slot::Evaluator => self.evaluator.as_mut().expect("slot of a running role"),
            Slot::Actor(i) => &mut self.actors[i],
        }
    }

    pub(crate) fn restarts(&self) -> u32 {
        self.all().map(|r| r.restarts).sum()
    }
}
