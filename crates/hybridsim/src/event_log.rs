//! The event log of a run, stored by column: an event costs no heap block
//! of its own. Guard names and labels are interned once per run (an event
//! keeps their indices), the states `y(t⁻)` and `y(t⁺)` of all events share
//! one buffer (`output.event_states` decides how many components, none
//! included), and the modes are the model's own values. An event is read
//! as an [`Event`], a view of one row.

use crate::name::Name;
use std::collections::HashMap;
use std::fmt;

/// The engine's kind of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
// Exhaustive: the report matches every kind, and a new one must make it say what it is.
pub enum EventKind {
    /// One or more guards changed domain (or a jump set holds).
    Guard,
    /// A time event.
    Time,
}

/// "No label" in the label column.
const NO_LABEL: u32 = u32::MAX;

/// The jumps of a run, in order of hybrid time.
#[derive(Clone)]
pub struct EventLog<M> {
    t: Vec<f64>,
    j: Vec<u64>,
    kind: Vec<EventKind>,
    label: Vec<u32>,
    /// Event `k`'s guards are `guard_ids[guards_end[k - 1]..guards_end[k]]`.
    guards_end: Vec<u32>,
    guard_ids: Vec<u32>,
    from: Vec<M>,
    to: Vec<M>,
    /// Components kept of each state; event `k`'s `y(t⁻)` and `y(t⁺)` are
    /// the two halves of `states[2·width·k..2·width·(k + 1)]`.
    width: usize,
    states: Vec<f64>,
    names: Names,
}

/// The interned names of a log: guard names and labels, each once.
#[derive(Clone)]
struct Names {
    table: Vec<Name>,
    index: HashMap<Name, u32>,
    /// The ids interned last (a relay's two guards, a PWM's edges).
    last: Vec<u32>,
}

impl Default for Names {
    fn default() -> Self {
        Names {
            table: Vec::new(),
            index: HashMap::new(),
            last: Vec::with_capacity(RECENT),
        }
    }
}

/// How many recent names [`Names::intern`] compares by address first.
const RECENT: usize = 4;

impl Names {
    fn intern(&mut self, name: &Name) -> u32 {
        // The common case: the same guard fires again, with the same
        // shared text (compared by address, before any hashing).
        if let Some(id) = self.last.iter().find(|&&id| Name::same(&self.table[id as usize], name)) {
            return *id;
        }
        let id = self.lookup(name);
        if self.last.len() < RECENT {
            self.last.push(id);
        } else {
            self.last.rotate_right(1);
            self.last[0] = id;
        }
        id
    }

    fn lookup(&mut self, name: &Name) -> u32 {
        if let Some(&id) = self.index.get(name.as_ref()) {
            return id;
        }
        let id = self.table.len() as u32;
        self.table.push(name.clone());
        self.index.insert(name.clone(), id);
        id
    }
}

impl<M> Default for EventLog<M> {
    fn default() -> Self {
        EventLog::new(0)
    }
}

impl<M> EventLog<M> {
    /// An empty log keeping `width` components of each state.
    pub fn new(width: usize) -> Self {
        EventLog {
            t: Vec::new(),
            j: Vec::new(),
            kind: Vec::new(),
            label: Vec::new(),
            guards_end: Vec::new(),
            guard_ids: Vec::new(),
            from: Vec::new(),
            to: Vec::new(),
            width,
            states: Vec::new(),
            names: Names::default(),
        }
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Components kept of each event's states.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The event times, in order.
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// Event `k`.
    pub fn get(&self, k: usize) -> Option<Event<'_, M>> {
        (k < self.len()).then(|| self.row(k))
    }

    /// The first event.
    pub fn first(&self) -> Option<Event<'_, M>> {
        self.get(0)
    }

    /// The last event.
    pub fn last(&self) -> Option<Event<'_, M>> {
        self.len().checked_sub(1).map(|k| self.row(k))
    }

    /// The events in order.
    pub fn iter(&self) -> Events<'_, M> {
        Events {
            log: self,
            front: 0,
            back: self.len(),
        }
    }

    /// The events `from..` (those of one instant, say).
    pub fn iter_from(&self, from: usize) -> Events<'_, M> {
        Events {
            log: self,
            front: from.min(self.len()),
            back: self.len(),
        }
    }

    fn row(&self, k: usize) -> Event<'_, M> {
        let g0 = if k == 0 { 0 } else { self.guards_end[k - 1] as usize };
        let g1 = self.guards_end[k] as usize;
        let s = 2 * self.width * k;
        let label = self.label[k];
        Event {
            t: self.t[k],
            j: self.j[k],
            kind: self.kind[k],
            label: (label != NO_LABEL).then(|| self.names.table[label as usize].as_ref()),
            guards: GuardNames {
                ids: &self.guard_ids[g0..g1],
                table: &self.names.table,
            },
            from: &self.from[k],
            to: &self.to[k],
            y_minus: &self.states[s..s + self.width],
            y_plus: &self.states[s + self.width..s + 2 * self.width],
        }
    }

    /// Appends an event. `guards` are the names of the guards that fired;
    /// `y_minus` and `y_plus` hold [`EventLog::width`] components each.
    #[allow(clippy::too_many_arguments)]
    pub fn push<'n>(
        &mut self,
        t: f64,
        j: u64,
        kind: EventKind,
        label: Option<&Name>,
        guards: impl IntoIterator<Item = &'n Name>,
        from: M,
        to: M,
        y_minus: &[f64],
        y_plus: &[f64],
    ) {
        debug_assert!(y_minus.len() == self.width && y_plus.len() == self.width);
        self.t.push(t);
        self.j.push(j);
        self.kind.push(kind);
        self.label.push(label.map_or(NO_LABEL, |l| self.names.intern(l)));
        for g in guards {
            let id = self.names.intern(g);
            self.guard_ids.push(id);
        }
        self.guards_end.push(self.guard_ids.len() as u32);
        self.from.push(from);
        self.to.push(to);
        self.states.extend_from_slice(y_minus);
        self.states.extend_from_slice(y_plus);
    }

    /// The mode in force at jump count `j`, the events starting from
    /// `mode0`.
    pub fn mode_at<'a>(&'a self, mode0: &'a M, j: u64) -> &'a M {
        match self.j.partition_point(|&jk| jk < j) {
            0 => mode0,
            k => &self.to[k - 1],
        }
    }

    /// The same log with every mode mapped by `f`, in order of time
    /// (`from` before `to` of each event).
    pub fn map_modes<N>(self, mut f: impl FnMut(M) -> N) -> EventLog<N> {
        let mut from = Vec::with_capacity(self.from.len());
        let mut to = Vec::with_capacity(self.to.len());
        for (a, b) in self.from.into_iter().zip(self.to) {
            from.push(f(a));
            to.push(f(b));
        }
        EventLog {
            t: self.t,
            j: self.j,
            kind: self.kind,
            label: self.label,
            guards_end: self.guards_end,
            guard_ids: self.guard_ids,
            from,
            to,
            width: self.width,
            states: self.states,
            names: self.names,
        }
    }
}

impl<M: fmt::Debug> fmt::Debug for EventLog<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<M: PartialEq> PartialEq for EventLog<M> {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().zip(other.iter()).all(|(a, b)| a == b)
    }
}

impl<'a, M> IntoIterator for &'a EventLog<M> {
    type Item = Event<'a, M>;
    type IntoIter = Events<'a, M>;
    fn into_iter(self) -> Events<'a, M> {
        self.iter()
    }
}

/// Events of a log, in order (all of them, or those of one instant).
pub struct Events<'a, M> {
    log: &'a EventLog<M>,
    front: usize,
    back: usize,
}

impl<M> Clone for Events<'_, M> {
    fn clone(&self) -> Self {
        Events { ..*self }
    }
}

impl<'a, M> Events<'a, M> {
    /// How many are left.
    pub fn len(&self) -> usize {
        self.back - self.front
    }

    /// Whether none are left.
    pub fn is_empty(&self) -> bool {
        self.front == self.back
    }

    /// The `k`-th of those left.
    pub fn get(&self, k: usize) -> Option<Event<'a, M>> {
        (k < self.len()).then(|| self.log.row(self.front + k))
    }
}

impl<M: fmt::Debug> fmt::Debug for Events<'_, M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries((*self).clone()).finish()
    }
}

impl<'a, M> Iterator for Events<'a, M> {
    type Item = Event<'a, M>;
    fn next(&mut self) -> Option<Event<'a, M>> {
        (self.front < self.back).then(|| {
            self.front += 1;
            self.log.row(self.front - 1)
        })
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.back - self.front;
        (n, Some(n))
    }
}

impl<M> DoubleEndedIterator for Events<'_, M> {
    fn next_back(&mut self) -> Option<Self::Item> {
        (self.front < self.back).then(|| {
            self.back -= 1;
            self.log.row(self.back)
        })
    }
}

impl<M> ExactSizeIterator for Events<'_, M> {}

/// One jump `(t, j) → (t, j + 1)`, as the log holds it.
pub struct Event<'a, M> {
    /// Time of the jump.
    pub t: f64,
    /// Jump counter before the jump.
    pub j: u64,
    /// Engine kind.
    pub kind: EventKind,
    /// The model's label, if it gave one.
    pub label: Option<&'a str>,
    /// Names of the guards that fired together, in guard order (none for
    /// a time event).
    pub guards: GuardNames<'a>,
    /// Mode before.
    pub from: &'a M,
    /// Mode after.
    pub to: &'a M,
    /// `y(t⁻)` (the components `output.event_states` keeps).
    pub y_minus: &'a [f64],
    /// `y(t⁺)` (the same components).
    pub y_plus: &'a [f64],
}

impl<M> Clone for Event<'_, M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Event<'_, M> {}

impl<M: fmt::Debug> fmt::Debug for Event<'_, M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Event")
            .field("t", &self.t)
            .field("j", &self.j)
            .field("kind", &self.kind)
            .field("label", &self.label)
            .field("guards", &self.guards)
            .field("from", self.from)
            .field("to", self.to)
            .field("y_minus", &self.y_minus)
            .field("y_plus", &self.y_plus)
            .finish()
    }
}

impl<M: PartialEq> PartialEq for Event<'_, M> {
    fn eq(&self, o: &Self) -> bool {
        self.t == o.t
            && self.j == o.j
            && self.kind == o.kind
            && self.label == o.label
            && self.guards == o.guards
            && self.from == o.from
            && self.to == o.to
            && self.y_minus == o.y_minus
            && self.y_plus == o.y_plus
    }
}

/// The names of the guards of one event (interned in its log).
#[derive(Clone, Copy)]
pub struct GuardNames<'a> {
    ids: &'a [u32],
    table: &'a [Name],
}

impl<'a> GuardNames<'a> {
    /// How many guards fired.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether none did (a time event).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The `i`-th name.
    pub fn get(&self, i: usize) -> Option<&'a str> {
        self.ids.get(i).map(|&id| self.table[id as usize].as_ref())
    }

    /// The names in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &'a str> + DoubleEndedIterator + 'a {
        let table = self.table;
        self.ids.iter().map(move |&id| table[id as usize].as_ref())
    }

    /// The names joined by `sep`.
    pub fn join(&self, sep: &str) -> String {
        self.iter().collect::<Vec<_>>().join(sep)
    }

    /// The names as owned strings.
    pub fn to_vec(&self) -> Vec<String> {
        self.iter().map(str::to_string).collect()
    }
}

impl fmt::Debug for GuardNames<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl PartialEq for GuardNames<'_> {
    fn eq(&self, o: &Self) -> bool {
        self.len() == o.len() && self.iter().eq(o.iter())
    }
}

impl<S: AsRef<str>> PartialEq<[S]> for GuardNames<'_> {
    fn eq(&self, o: &[S]) -> bool {
        self.len() == o.len() && self.iter().eq(o.iter().map(AsRef::as_ref))
    }
}

impl<S: AsRef<str>, const N: usize> PartialEq<[S; N]> for GuardNames<'_> {
    fn eq(&self, o: &[S; N]) -> bool {
        *self == o[..]
    }
}

impl<S: AsRef<str>> PartialEq<Vec<S>> for GuardNames<'_> {
    fn eq(&self, o: &Vec<S>) -> bool {
        *self == o[..]
    }
}

#[cfg(feature = "serde")]
mod serialize {
    use super::{Event, EventLog, GuardNames};
    use serde::ser::{SerializeSeq, SerializeStruct};
    use serde::{Serialize, Serializer};

    impl Serialize for GuardNames<'_> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(self.iter())
        }
    }

    impl<M: Serialize> Serialize for Event<'_, M> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut st = s.serialize_struct("Event", 9)?;
            st.serialize_field("t", &self.t)?;
            st.serialize_field("j", &self.j)?;
            st.serialize_field("kind", &self.kind)?;
            match self.label {
                Some(label) => st.serialize_field("label", label)?,
                None => st.skip_field("label")?,
            }
            st.serialize_field("guards", &self.guards)?;
            st.serialize_field("from", self.from)?;
            st.serialize_field("to", self.to)?;
            st.serialize_field("y_minus", self.y_minus)?;
            st.serialize_field("y_plus", self.y_plus)?;
            st.end()
        }
    }

    impl<M: Serialize> Serialize for EventLog<M> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let mut seq = s.serialize_seq(Some(self.len()))?;
            for e in self.iter() {
                seq.serialize_element(&e)?;
            }
            seq.end()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_what_was_pushed_with_names_interned_once() {
        let mut log = EventLog::new(2);
        let (a, b): (Name, Name) = ("a".into(), "b".to_string().into());
        log.push(
            1.0,
            0,
            EventKind::Guard,
            None,
            [&a, &b],
            'x',
            'y',
            &[1.0, 2.0],
            &[3.0, 4.0],
        );
        log.push(
            2.0,
            1,
            EventKind::Time,
            Some(&b),
            [],
            'y',
            'x',
            &[5.0, 6.0],
            &[7.0, 8.0],
        );
        log.push(
            3.0,
            2,
            EventKind::Guard,
            None,
            [&b],
            'x',
            'x',
            &[9.0, 10.0],
            &[11.0, 12.0],
        );
        assert_eq!(log.names.table.len(), 2, "a and b, each once");
        assert_eq!(log.len(), 3);
        let e = log.get(1).unwrap();
        assert_eq!((e.t, e.j, e.kind, e.label), (2.0, 1, EventKind::Time, Some("b")));
        assert!(e.guards.is_empty());
        assert_eq!((*e.from, *e.to), ('y', 'x'));
        assert_eq!((e.y_minus, e.y_plus), (&[5.0, 6.0][..], &[7.0, 8.0][..]));
        assert_eq!(log.first().unwrap().guards, ["a", "b"]);
        assert_eq!(log.last().unwrap().guards, ["b"]);
        assert_eq!(log.iter().rev().map(|e| e.t).collect::<Vec<_>>(), [3.0, 2.0, 1.0]);
        assert_eq!(log.iter_from(2).count(), 1);
        assert!(log.get(3).is_none());
        let mapped = log.clone().map_modes(|m| m as u32);
        assert_eq!(*mapped.get(1).unwrap().from, 'y' as u32);
        assert_eq!(mapped.times(), log.times());
    }
}
